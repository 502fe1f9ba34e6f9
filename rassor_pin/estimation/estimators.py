"""Every mass estimator by name, on one θ̂ and history stack, and along a history θ̂(t).

``physical`` (the default, :mod:`rassor_pin.estimation.physical`) and ``physical_nooffset``
(the same on the stack's θ block, nuisance columns ignored) work on every robot and payload
link; the paper's closed forms (:data:`~rassor_pin.estimation.paper_estimators.PAPER_ESTIMATORS`)
on a robot of the paper's structure in its θ, for its (one) regolith link. The measured
evidence for the default (the robustness table) is in docs/robustness.md and the README.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..control.icl import StackData
from . import plausibility
from .paper_estimators import PAPER_ESTIMATORS, eq17_series, theta_covariance
from .payload_model import PayloadModel
from .physical import MassEstimate, not_identifiable, physical_masses, spd_solve

__all__ = [
    "DEFAULT_ESTIMATOR",
    "ESTIMATOR_NAMES",
    "estimate_all",
    "judged",
    "physical_series",
    "project",
    "series",
]

DEFAULT_ESTIMATOR = "physical"
"""The estimator whose value is reported as a payload's mass."""
ESTIMATOR_NAMES = ("physical", "physical_nooffset", *PAPER_ESTIMATORS)
"""Every estimator's name."""


def _paper_constants(model: PayloadModel):  # type: ignore[no-untyped-def]
    paper = model.robot.paper
    if model.param.kind != "paper" or paper is None:
        return None
    return paper.constants


def project(model: PayloadModel, theta: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """z = argmin (A z + c − θ)ᵀ W (A z + c − θ); returns (z, (AᵀWA)⁻¹)."""
    H = model.A.T @ W @ model.A
    z, H_inv, _ = spd_solve(H, model.A.T @ W @ (np.asarray(theta, dtype=float) - model.c))
    return z, H_inv


def _projected(
    model: PayloadModel, theta: np.ndarray, cov: np.ndarray | None
) -> dict[str, MassEstimate]:
    """``physical`` without a stack: θ̂ projected in the metric cov⁻¹ (identity if none)."""
    if not np.all(np.isfinite(theta)):
        return {
            b.link: not_identifiable("physical", "θ̂ is not finite", b.link) for b in model.bases
        }
    W = np.linalg.pinv(cov) if cov is not None else np.eye(model.param.n)
    z, H_inv = project(model, theta, W)
    J = model.mass_rows()
    out = {}
    for k, b in enumerate(model.bases):
        if not (b.identifiable and np.all(np.isfinite(z))):
            out[b.link] = not_identifiable("physical", "θ̂ does not determine the mass", b.link)
            continue
        var = float(J[k] @ H_inv @ J[k]) if cov is not None else math.nan
        std = math.sqrt(max(var, 0.0)) if math.isfinite(var) else math.nan
        out[b.link] = MassEstimate("physical", float(J[k] @ z), std, True, link=b.link)
    return out


def judged(m: MassEstimate, limit: float) -> MassEstimate:
    """``m`` made not identifiable when implausible for a payload of at most ``limit`` kg
    (:func:`~rassor_pin.estimation.plausibility.mass_problem`); a negative mass within its
    noise at the physical bound 0 kg (the maximum-likelihood estimate under m ≥ 0 of a Gaussian
    estimate), the unconstrained value kept in ``details["unconstrained_kg"]``."""
    if not m.identifiable:
        return m
    bad = plausibility.mass_problem(m.kg, m.std_kg, limit)
    if bad:
        return not_identifiable(m.name, f"implausible: {bad}", m.link)
    if m.kg >= 0:
        return m
    return dataclasses.replace(m, kg=0.0, details={**m.details, "unconstrained_kg": m.kg})


def estimate_all(
    theta_hat: np.ndarray,
    model: PayloadModel,
    *,
    stack: StackData | None = None,
    theta_cov: np.ndarray | None = None,
    link: str | None = None,
) -> dict[str, MassEstimate]:
    """Every estimator that applies, for one payload link (default: the model's first),
    each :func:`judged` against the link's plausible range.

    Args:
        theta_hat: θ̂, shape (p,).
        model: The payload model (the robot and its parameterization).
        stack: The history stack (e.g. :meth:`HistoryStack.snapshot`, or a rebuilt one).
        theta_cov: Covariance of θ̂ for the closed forms (default s² S⁻¹ from the stack).
        link: The payload link.
    """
    if not model.links:
        return {}
    link = link or model.links[0]
    out: dict[str, MassEstimate] = {}
    if stack is not None:
        out["physical"] = physical_masses(model, stack)[link]
        out["physical_nooffset"] = physical_masses(
            model, stack, use_extra=False, name="physical_nooffset"
        )[link]
    else:
        out["physical"] = _projected(model, theta_hat, theta_cov)[link]
    constants = _paper_constants(model)
    if constants is not None and link == model.robot.paper.regolith_link:  # type: ignore[union-attr]
        cov = theta_cov if theta_cov is not None else theta_covariance(model, stack)
        for name, f in PAPER_ESTIMATORS.items():
            out[name] = f(np.asarray(theta_hat, dtype=float), constants, cov)
    limit = plausibility.payload_limit(model.robot, link)
    return {name: judged(m, limit) for name, m in out.items()}


def physical_series(model: PayloadModel, theta_hist: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Each payload link's mass along θ̂(t) (n, p), θ̂ projected in the metric W (e.g. the
    final stack's S), shape (n, P); NaN where the projection does not determine it."""
    H = model.A.T @ W @ model.A
    _, H_inv, _ = spd_solve(H, np.zeros(model.n_unknowns))
    if not np.all(np.isfinite(H_inv)):
        return np.full((theta_hist.shape[0], len(model.bases)), np.nan)
    P = H_inv @ model.A.T @ W
    return (np.asarray(theta_hist, dtype=float) - model.c) @ P.T @ model.mass_rows().T


def series(
    name: str, theta_hist: np.ndarray, model: PayloadModel, *, stack: StackData | None = None
) -> np.ndarray:
    """One estimator along a history θ̂(t) (n, p) → the first payload link's mass [kg], NaN
    where not identifiable (for plotting). ``physical`` projects each θ̂(t) in the metric of
    ``stack`` (its θ block, e.g. the final one), else in the identity metric.

    Raises:
        KeyError: an unknown estimator, or a paper estimator on another structure.
    """
    th = np.asarray(theta_hist, dtype=float)
    if name.startswith("physical"):
        W = stack.theta_block().S if stack is not None else np.eye(model.param.n)
        return physical_series(model, th, W)[:, 0]
    constants = _paper_constants(model)
    if name not in PAPER_ESTIMATORS or constants is None:
        raise KeyError(f"estimator {name!r} does not apply; one of {ESTIMATOR_NAMES}")
    if name == "eq17":
        return eq17_series(th, constants)
    f = PAPER_ESTIMATORS[name]
    out = np.empty(th.shape[0])
    for i, row in enumerate(th):
        est = f(row, constants)
        out[i] = est.kg if est.identifiable else math.nan
    return out
