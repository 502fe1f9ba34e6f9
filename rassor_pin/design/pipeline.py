"""One exciting-trajectory design for any robot and its payload links.

:func:`design_excitation` runs named steps: the payload fit's rows
(:class:`~rassor_pin.design.response.PayloadResponse`), the limits
(:func:`~rassor_pin.design.limits.design_limits`), the start
(:func:`~rassor_pin.design.problem.feasible_start`), :func:`search` (SLSQP on the coefficients at
each base frequency of a log-spaced grid and seeded reversal-sign patterns; the best objective
wins, deterministic for a seed), :func:`verified` (every limit re-checked on a fine grid over
one period, the amplitudes shrunk about the offsets until it holds: the centre is feasible and
every limit but the effort convex in them) and the 1 kHz ICL stack along q = q_d
(:func:`~rassor_pin.design.excitation.excitation`), whose σ is the score: unlike λ_min of the
payload block it does not mix units (a mass, first moments, inertias) and says which mass is weak.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..control.trajectory import CosineTrajectory
from ..exceptions import NonPhysicalParameterError
from ..model.robot import RobotModel
from .excitation import Excitation, excitation
from .limits import DesignLimits, LimitReport, check_limits, design_limits
from .problem import (
    CoefficientProblem,
    CosineSeries,
    DesignSettings,
    Start,
    feasible_start,
    first_guess,
)
from .response import PayloadResponse

__all__ = ["Candidate", "DesignResult", "DesignSettings", "design_excitation", "search", "verified"]

SHRINK_FACTOR = 0.97
"""Amplitude factor per step of :func:`verified`."""
MAX_SHRINK_STEPS = 200
"""Steps of :func:`verified` before it gives up (0.97²⁰⁰ ≈ 0.002)."""
CHECK_SAMPLES = 4096
"""Samples per period of the fine check."""

Progress = Callable[[int, int], None]  # called with (local optimisations done, total)


@dataclass(frozen=True, eq=False)
class Candidate:
    """One local optimum: its coefficients, objective and problem (ω0, reversal signs κ)."""

    y: np.ndarray
    objective: float
    problem: CoefficientProblem


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The designed trajectory (``series``; its scenario form :attr:`trajectory`) and how it
    was found: the payload ``links``, ``limits``, ``start`` and ``settings``; ``report``: every
    margin over one period on :data:`CHECK_SAMPLES` samples; ``excitation``: the 1 kHz ICL stack
    along q = q_d over the horizon; ``objective``: the best score; ``shrink``: the amplitude
    factor of the fine check (1: none); ``scan``: (ω0, best objective or inf) per base
    frequency; ``solves``, ``evaluations``, ``wall_s``: local optimisations, objective
    evaluations, time [s]."""

    series: CosineSeries
    links: tuple[str, ...]
    limits: DesignLimits
    start: Start
    report: LimitReport
    excitation: Excitation
    objective: float
    shrink: float
    settings: DesignSettings
    scan: tuple[tuple[float, float], ...]
    solves: int
    evaluations: int
    wall_s: float = 0.0

    @property
    def trajectory(self) -> CosineTrajectory:
        return self.series.trajectory()

    @property
    def sigma(self) -> dict[str, float]:
        """Link → predicted σ of its mass after the horizon per unit torque noise [kg]."""
        return self.excitation.sigma_final


def _kappas(n: int, starts: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Reversal-sign patterns: all +1, alternating, then seeded random ones."""
    fixed = [np.ones(n), np.where(np.arange(n) % 2 == 0, 1.0, -1.0)]
    out = fixed[: min(starts, 2 if n > 1 else 1)]
    while len(out) < starts:
        out.append(rng.choice([-1.0, 1.0], n))
    return out


def search(
    response: PayloadResponse,
    limits: DesignLimits,
    start: Start,
    settings: DesignSettings,
    progress: Progress | None = None,
) -> tuple[list[Candidate], int]:
    """Step 4 (module doc): the local optima found and the objective evaluations spent."""
    rng = np.random.default_rng(settings.seed)
    kappas = _kappas(response.robot.nv, settings.starts, rng)
    found, evaluations = [], 0
    for done, (omega, kappa) in enumerate(itertools.product(settings.frequencies(), kappas), 1):
        prob = CoefficientProblem(
            response, limits, start.center, start.room, float(omega), kappa, settings
        )
        y0 = first_guess(prob, rng)
        out = prob.solve(y0) if y0 is not None else None
        if out is not None:
            found.append(Candidate(*out, prob))
        evaluations += prob.evaluations
        if progress is not None:
            progress(done, settings.solves)
    return found, evaluations


def verified(
    series: CosineSeries, response: PayloadResponse, limits: DesignLimits
) -> tuple[CosineSeries, LimitReport, float]:
    """Step 5: the series shrunk until every limit holds on the fine grid, report, factor.

    Raises:
        NonPhysicalParameterError: no amplitude factor fits (not seen: the centre can be held).
    """
    factor = 1.0
    for _ in range(MAX_SHRINK_STEPS):
        s = series.scaled(factor)
        report = check_limits(
            s.trajectory(), response, limits, duration=s.period, samples=CHECK_SAMPLES
        )
        if report.ok:
            return s, report, factor
        factor *= SHRINK_FACTOR
    bad = report.violations()
    msg = f"the designed trajectory still violates {sorted(bad)} at {factor:.3g} × its amplitudes"
    raise NonPhysicalParameterError(f"{msg}: widen the limits", "limits", bad)


def design_excitation(
    robot: RobotModel,
    payload_links: Sequence[str] | None = None,
    limits: DesignLimits | None = None,
    settings: DesignSettings | None = None,
    *,
    progress: Progress | None = None,
    response: PayloadResponse | None = None,
) -> DesignResult:
    """Design an exciting trajectory for any fixed-base ``robot``'s ``payload_links`` (default:
    its own; their URDF masses are the nominal ones) within ``limits`` (default
    :func:`~rassor_pin.design.limits.design_limits`) (module doc). ``progress`` is called with
    (done, total) after each local optimisation; ``response``: a prebuilt
    :class:`~rassor_pin.design.response.PayloadResponse` of the same robot and links.

    Raises:
        UrdfError: no payload link, or one whose mass never acts.
        NonPhysicalParameterError: limits that admit no trajectory.
    """
    st = settings or DesignSettings()
    t0 = time.perf_counter()
    resp = response or PayloadResponse(robot, payload_links)
    lim = limits or design_limits(robot)
    start = feasible_start(resp, lim)
    found, evaluations = search(resp, lim, start, st, progress)
    if not found:
        msg = (
            f"no exciting trajectory fits {resp.robot.name}'s limits at any base frequency "
            f"scanned (speed {lim.speed.round(3).tolist()}, accel {lim.accel.round(3).tolist()}, "
            f"effort {lim.effort.round(3).tolist()}): widen them, lower the base frequencies or "
            "raise --max-accel"
        )
        raise NonPhysicalParameterError(msg, "limits", lim.to_dict())
    best = min(found, key=lambda c: c.objective)
    series, report, factor = verified(best.problem.series(best.y), resp, lim)
    scan = tuple(
        (float(w), min([c.objective for c in found if c.problem.omega == w], default=math.inf))
        for w in st.frequencies()
    )
    return DesignResult(
        series=series,
        links=resp.links,
        limits=lim,
        start=start,
        report=report,
        excitation=excitation(series.trajectory(), resp, horizon=st.horizon, window=st.window),
        objective=best.objective,
        shrink=factor,
        settings=st,
        scan=scan,
        solves=st.solves,
        evaluations=evaluations,
        wall_s=time.perf_counter() - t0,
    )
