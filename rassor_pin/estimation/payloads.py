"""Payload masses of any robot: a physically consistent fit of the payload links' parameters.

The generalisation of :func:`rassor_pin.estimation.payload.physical` to any URDF. Some fixed
links (the payloads: regolith in a drum, soil in a bucket, a tool at a flange) have unknown
inertial parameters; everything else in the URDF is trusted. With φ_p the 10 standard
parameters of payload p in its own link frame ([m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz],
about the link frame's origin) and f the friction coefficients, the base parameters are affine
in the unknowns x = [φ_1, …, φ_P, f_v, f_s]:

    θ_b = K (π_known + Σ_p P_p X_p φ_p) + [f_v; f_s] = A x + c,

with K the base-parameter combinations, X_p the link-to-joint-frame map of the parameters
(:func:`~rassor_pin.dynamics.base_params.transform_parameters`), P_p the body's slot in π and
π_known the URDF's π without its payloads. Given the normal equations of the data in base
coordinates, S = Σ 𝒴ᵀ𝒴 and b = Σ 𝒴ᵀ𝒯 (an ICL history stack, or Y1 rows and torques), the fit
(:func:`fit_payloads`) minimises

    J(x) = (A x + c)ᵀ S (A x + c) − 2 bᵀ (A x + c)

1. unconstrained, in the directions the data determine (eigen-decomposition of the
   Jacobi-scaled H = Aᵀ S A, relative eigenvalue cut :data:`RCOND`), keeping the URDF's nominal
   payload values in the others (a planar arm never sees a payload's inertia about the other
   axes); a payload's mass is *identifiable* when its direction lies in H's range;
2. then, if any payload's pseudo-inertia [[½ tr(I) 1 − I, h], [hᵀ, m]] is not positive
   semidefinite (physically inconsistent, e.g. noise), again under that constraint, with each
   pseudo-inertia written as L Lᵀ (L lower triangular: consistent by construction) and
   ``scipy.optimize.least_squares`` on ‖Λ^½ Uᵀ D (x − x_1)‖ (the same J) plus a 1e-6-weighted
   pull toward the nominal values that fixes the unidentified directions.

Uncertainty, as in :mod:`rassor_pin.estimation.payload`: Cov(x) = s² H⁺, with s² the residual
variance per degree of freedom. From raw rows (``tss`` known) s² = RSS(x*) / (rows − rank H);
from a stack alone s² = (J(x*) − min_θ J) / (rank S − rank H), the constraint violation of the
unconstrained base-parameter fit (which, like the paper route, needs no noise model and widens
when the data break the physical structure).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dynamics.base_params import BaseParameters, transform_parameters
from ..exceptions import UrdfError

__all__ = [
    "CONSISTENCY_TOL",
    "RCOND",
    "BaseStack",
    "PayloadEstimate",
    "PayloadFit",
    "PayloadModel",
    "fit_payloads",
    "pseudo_inertia",
]

RCOND = 1e-12
"""Eigenvalues of the Jacobi-scaled Aᵀ S A below this fraction of the largest count as not
excited (as :data:`rassor_pin.estimation.payload.RCOND`)."""
IDENTIFIABLE_TOL = 1e-6
"""A payload's mass is identifiable when the part of its (scaled) direction outside Aᵀ S A's
range is below this (0 when the data determine it; 1 when they do not touch it)."""
CONSISTENCY_TOL = 1e-9
"""Largest accepted negative eigenvalue of a pseudo-inertia, relative to its largest entry
(rounding of a point mass, whose pseudo-inertia is singular)."""
PRIOR_WEIGHT = 1e-6
"""Weight of the pull toward the nominal payload in the constrained fit, relative to the data
term's scale: it decides only what the data leave free (bias on determined values ~1e-12)."""


def pseudo_inertia(params: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia [[Σ, h], [hᵀ, m]], Σ = ½ tr(I) 1 − I, of 10 parameters; it is
    positive semidefinite exactly for physically consistent bodies (Wensing et al. 2017)."""
    m, h = params[0], params[1:4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = params[4:10]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _params_of_pseudo(J: np.ndarray) -> np.ndarray:
    """Inverse of :func:`pseudo_inertia`: I = tr(Σ) 1 − Σ."""
    Sig = J[:3, :3]
    inertia = np.trace(Sig) * np.eye(3) - Sig
    return np.array(
        [
            J[3, 3],
            J[0, 3],
            J[1, 3],
            J[2, 3],
            inertia[0, 0],
            inertia[0, 1],
            inertia[1, 1],
            inertia[0, 2],
            inertia[1, 2],
            inertia[2, 2],
        ]
    )


def _consistent(params: np.ndarray) -> bool:
    J = pseudo_inertia(params)
    scale = max(float(np.abs(J).max()), 1e-300)
    return float(np.linalg.eigvalsh(J)[0]) >= -CONSISTENCY_TOL * scale


# --- the data --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BaseStack:
    """Normal equations in base-parameter coordinates: S = Σ 𝒴ᵀ𝒴, b = Σ 𝒴ᵀ𝒯.

    Attributes:
        S: Shape (p, p).
        b: Shape (p,).
        points: Number of data points (windows or samples) summed.
        tss: Σ 𝒯ᵀ𝒯 if known (then s² comes from the residual).
        rows: Number of scalar rows summed (for the residual's degrees of freedom).
    """

    S: np.ndarray
    b: np.ndarray
    points: int
    tss: float | None = None
    rows: int = 0

    @classmethod
    def from_samples(cls, Y: np.ndarray, tau: np.ndarray) -> BaseStack:
        """From regressor rows Y (n, N, p) or (m, p) and torques (n, N) or (m,)."""
        Y = np.asarray(Y, dtype=float)
        p = Y.shape[-1]
        Yr = Y.reshape(-1, p)
        t = np.asarray(tau, dtype=float).reshape(-1)
        if t.size != Yr.shape[0]:
            raise ValueError(f"{Yr.shape[0]} regressor rows but {t.size} torques")
        return cls(Yr.T @ Yr, Yr.T @ t, Y.shape[0], float(t @ t), int(t.size))

    @classmethod
    def of(cls, obj: Any) -> BaseStack:
        """A :class:`BaseStack` from one, a mapping or object with ``S``, ``b`` (``points``,
        ``tss``), or a tuple ``(S, b[, points])``."""
        if isinstance(obj, BaseStack):
            return obj
        if isinstance(obj, Mapping):
            S, b, pts, tss = obj["S"], obj["b"], obj.get("points", 0), obj.get("tss")
        elif isinstance(obj, tuple | list):
            S, b = obj[0], obj[1]
            pts, tss = (obj[2] if len(obj) > 2 else 0), None
        else:
            S, b = obj.S, obj.b
            pts = getattr(obj, "points", getattr(obj, "stack_points", 0))
            tss = getattr(obj, "tss", None)
        return cls(np.array(S, dtype=float), np.array(b, dtype=float).reshape(-1), int(pts), tss)


# --- results ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class PayloadEstimate:
    """One payload's fit.

    Attributes:
        link: The payload link.
        mass_kg: Estimated mass [kg] (NaN when not identifiable).
        std_kg: One-sigma uncertainty [kg] (NaN when unknown).
        identifiable: Whether the data determine the mass.
        reason: Why not (empty otherwise).
        params: The fitted 10 parameters in the link's frame (SI).
        nominal_kg: The URDF's mass of the link [kg].
    """

    link: str
    mass_kg: float
    std_kg: float
    identifiable: bool
    reason: str
    params: np.ndarray = field(repr=False)
    nominal_kg: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (NaN → None)."""

        def f(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "mass_hat_kg": f(self.mass_kg),
            "mass_std_kg": f(self.std_kg),
            "identifiable": self.identifiable,
            "reason": self.reason,
            "nominal_kg": f(self.nominal_kg),
        }


@dataclass(frozen=True, eq=False)
class PayloadFit:
    """The fit of every payload.

    Attributes:
        payloads: Per link, in the order given.
        x: The unknowns [φ_1 … φ_P, friction], shape (10 P + 2 N or 10 P,).
        theta: The fitted θ_b = A x + c, shape (p,).
        cov: s² H⁺ of x (NaN when s² is unknown).
        s2: Residual variance per degree of freedom.
        constrained: Whether the consistency constraint was active.
        rank: Rank of the scaled Aᵀ S A.
    """

    payloads: dict[str, PayloadEstimate]
    x: np.ndarray
    theta: np.ndarray
    cov: np.ndarray
    s2: float
    constrained: bool
    rank: int

    def masses(self) -> dict[str, float]:
        """Link → estimated mass [kg]."""
        return {k: v.mass_kg for k, v in self.payloads.items()}


# --- the model -------------------------------------------------------------------------------


class PayloadModel:
    """θ_b = A x + c for unknown payload links and a trusted rest of the URDF.

    Args:
        base: The robot's base parameters.
        links: Payload link names (each fixed to a moving body).
        estimate_friction: Also estimate the friction coefficients (as the paper route does);
            otherwise the URDF's are trusted.

    Raises:
        UrdfError: an unknown link, a link fixed to the world, or a repeated name.
    """

    def __init__(
        self, base: BaseParameters, links: Sequence[str], *, estimate_friction: bool = True
    ) -> None:
        robot = base.robot
        links = tuple(links)
        if not links:
            raise UrdfError("no payload link given; name at least one", robot.urdf_path)
        if len(set(links)) != len(links):
            raise UrdfError(f"payload links {list(links)} repeat a name", robot.urdf_path)
        self.base, self.links, self.estimate_friction = base, links, estimate_friction
        nP, nf = 10 * len(links), base.n_friction
        self.n_unknowns = nP + (nf if estimate_friction else 0)
        A = np.zeros((base.n_base, self.n_unknowns))
        pi_known = robot.pi.copy()
        self.nominal = np.zeros(self.n_unknowns)
        for k, link in enumerate(links):
            body, placement = robot.link_frame(link)
            X = np.column_stack([transform_parameters(placement, e) for e in np.eye(10)])
            phi0 = robot.link_inertials.get(link, np.zeros(10))
            sl = slice(10 * body, 10 * body + 10)
            pi_known[sl] -= X @ phi0
            A[: base.n_base_rigid, 10 * k : 10 * k + 10] = base.K[:, sl] @ X
            self.nominal[10 * k : 10 * k + 10] = phi0
        c = np.concatenate([base.K @ pi_known, np.zeros(nf)])
        friction = np.concatenate([robot.model.damping, robot.model.friction])
        if estimate_friction:
            A[base.n_base_rigid :, nP:] = np.eye(nf)
            self.nominal[nP:] = friction
        else:
            c[base.n_base_rigid :] = friction
        self.A, self.c, self.pi_known = A, c, pi_known

    def theta(self, x: np.ndarray) -> np.ndarray:
        """θ_b = A x + c."""
        return self.A @ x + self.c

    def fit(self, stack: Any) -> PayloadFit:
        """The payload fit on a :class:`BaseStack` (or anything :meth:`BaseStack.of` takes)."""
        return fit_payloads(self, stack)


def _scaled_eig(H: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Jacobi scale d (1 where H's diagonal is 0), eigenvalues and vectors of D⁻¹ H D⁻¹."""
    d = np.sqrt(np.clip(np.diag(H), 0.0, None))
    d = np.where(d > 0, d, 1.0)
    w, V = np.linalg.eigh(0.5 * (H + H.T) / np.outer(d, d))
    return d, w, V


def fit_payloads(model: PayloadModel, stack: Any) -> PayloadFit:
    """Fit the payloads of ``model`` to the data (see the module doc)."""
    st = BaseStack.of(stack)
    p = model.base.n_base
    if st.S.shape != (p, p) or st.b.shape != (p,):
        raise ValueError(
            f"the stack has S {st.S.shape}, b {st.b.shape}; this robot has {p} base parameters"
        )
    A, c = model.A, model.c
    H = A.T @ st.S @ A
    r = A.T @ (st.b - st.S @ c)
    d, w, V = _scaled_eig(H)
    keep = w > RCOND * max(float(w[-1]), 0.0) if w[-1] > 0 else np.zeros_like(w, dtype=bool)
    U, lam = V[:, keep], w[keep]
    x0 = model.nominal
    step = U @ ((U.T @ ((r - H @ x0) / d)) / lam) if lam.size else np.zeros_like(x0)
    x = x0 + step / d
    constrained = False
    if lam.size and not all(_consistent(x[10 * k : 10 * k + 10]) for k in range(len(model.links))):
        x = _constrained(model, x, x0, d, U, lam, V[:, ~keep])
        constrained = True
    theta = A @ x + c
    H_pinv = (U / lam) @ U.T / np.outer(d, d) if lam.size else np.zeros_like(H)
    s2 = _residual_variance(st, theta, int(lam.size))
    cov = s2 * H_pinv if math.isfinite(s2) else np.full_like(H, np.nan)
    null = V[:, ~keep]
    payloads = {}
    for k, link in enumerate(model.links):
        i = 10 * k
        outside = float(np.linalg.norm(null[i])) if null.size else 0.0
        ident = bool(lam.size) and outside < IDENTIFIABLE_TOL
        nominal = float(x0[i])
        if ident:
            std = math.sqrt(cov[i, i]) if math.isfinite(cov[i, i]) and cov[i, i] >= 0 else math.nan
            est = PayloadEstimate(link, float(x[i]), std, True, "", x[i : i + 10].copy(), nominal)
        else:
            why = (
                f"the data ({st.points} points) do not determine the mass of {link!r} "
                f"({outside:.2g} of its direction is unexcited); excite the joints it loads"
            )
            est = PayloadEstimate(
                link, math.nan, math.nan, False, why, x[i : i + 10].copy(), nominal
            )
        payloads[link] = est
    return PayloadFit(payloads, x, theta, cov, s2, constrained, int(lam.size))


def _residual_variance(st: BaseStack, theta: np.ndarray, rank_h: int) -> float:
    """s² per degree of freedom (module doc)."""
    fit_term = float(theta @ st.S @ theta - 2.0 * st.b @ theta)
    if st.tss is not None and st.rows > rank_h:
        return max(st.tss + fit_term, 0.0) / (st.rows - rank_h)
    w, V = np.linalg.eigh(0.5 * (st.S + st.S.T))
    good = w > RCOND * max(float(w[-1]), 0.0)
    dof = int(np.count_nonzero(good)) - rank_h
    if dof <= 0:
        return math.nan
    bSb = float(((V[:, good].T @ st.b) ** 2 / w[good]).sum())
    return max(fit_term + bSb, 0.0) / dof


def _constrained(
    model: PayloadModel,
    x_u: np.ndarray,
    x0: np.ndarray,
    d: np.ndarray,
    U: np.ndarray,
    lam: np.ndarray,
    null: np.ndarray,
) -> np.ndarray:
    """argmin J(x) over consistent payloads: pseudo-inertias L Lᵀ, least squares on L; the
    pull toward the nominal x0 acts only in the unexcited directions ``null`` (scaled)."""
    from scipy.optimize import least_squares

    P = len(model.links)
    tril = np.tril_indices(4)
    sqrt_lam = np.sqrt(lam)
    mu = PRIOR_WEIGHT * math.sqrt(float(lam.max()))

    def unpack(z: np.ndarray) -> np.ndarray:
        x = x_u.copy()
        for k in range(P):
            L = np.zeros((4, 4))
            L[tril] = z[10 * k : 10 * k + 10]
            x[10 * k : 10 * k + 10] = _params_of_pseudo(L @ L.T)
        x[10 * P :] = z[10 * P :]
        return x

    def residual(z: np.ndarray) -> np.ndarray:
        x = unpack(z)
        return np.concatenate([sqrt_lam * (U.T @ (d * (x - x_u))), mu * (null.T @ (d * (x - x0)))])

    z0 = np.empty(x_u.size)
    for k in range(P):
        J = pseudo_inertia(x_u[10 * k : 10 * k + 10])
        ev, EV = np.linalg.eigh(J)
        floor = 1e-6 * max(float(ev[-1]), 1e-12)
        L = np.linalg.cholesky((EV * np.maximum(ev, floor)) @ EV.T)
        z0[10 * k : 10 * k + 10] = L[tril]
    z0[10 * P :] = x_u[10 * P :]
    sol = least_squares(residual, z0, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    return unpack(sol.x)
