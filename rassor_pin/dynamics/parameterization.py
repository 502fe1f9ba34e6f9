"""Which parameter vector the controller and the estimators use, and its maps to Pinocchio.

Pinocchio writes inverse dynamics as τ = Y_π(q, q̇, q̈) π, π the 10 standard parameters of
every body (:mod:`rassor_pin.model.inertia`). A :class:`Parameterization` has p = r + 2N
columns: r rigid parameters θ_r = K π and, per joint, a viscous (q̇_i) and a Coulomb
(sgn q̇_i) friction column. Its regressor is

    Y(q, q̇, q̈) = [Y_π(q, q̇, q̈) − Y_π(q, 0, 0)] B_in + Y_π(q, 0, 0) B_g + [diag q̇ | diag sgn q̇]

so that Y θ = Y_π π + F(q̇) for every π of the structure. Three kinds (:data:`KINDS`):

* ``base``: the base (identifiable) parameters of any robot: B_in = B_g = E, a column
  selection of Y_π found numerically (pivoted QR on random states), K = [I | β] regrouping the
  dependent columns (for a planar arm the first is arm.Izz + a1² drum.m).
* ``split``: the gravity-split base parameters: the inertial part Y_π(q, q̇, q̈) − Y_π(q, 0, 0)
  and the gravity part Y_π(q, 0, 0) each get their own base columns, so a first moment appears
  twice (in M and C, and in g), as in the paper, where p3 = a1 G2 / g.
* ``paper``: the paper's θ = [p1, p2, p3, G1, G2, f_v1, f_v2, f_s1, f_s2] of a robot of its
  structure (:mod:`rassor_pin.model.paper_view`), an exact linear view of the split base
  parameters: θ_split = V θ for every θ (:func:`embedding`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..model.inertia import PARAMETER_NAMES
from ..model.robot import RobotModel
from ..params import THETA_NAMES, THETA_UNITS, unit_text

KINDS = ("paper", "base", "split")
"""The parameterizations by name."""
RANK_RTOL = 1e-9
"""Numerical rank tolerance on |R_jj| / |R_00| (pivoted QR, unit-norm columns). Y_π carries a
few hundred ε of relative error, so a dependent column leaves ≈ √rows · 1e-13 (measured ≤ 3e-14,
tests/test_base_params.py); a genuine one the smallest relative lever (1 mm on a 1 m arm: 1e-3;
measured ≥ 1e-3). 1e-9 sits in the gap; the rank depends on gravity's direction, not its size."""
BETA_ZERO = 1e-11
"""Regrouping coefficients (unit-norm columns) below this are rounding, set to 0."""
ZERO_COLUMN_RTOL = 1e-12
"""A stack column below this times the largest column's norm is rounding (a UR5 gravity column
of 1e-15 next to ~10): left out, as scaling it to unit norm would make it independent."""
N_SAMPLES = 40
"""Random states in the rank stack: 40 N rows for 10 N columns."""
_UNITS = {"m": "kg", "mx": "kg*m", "my": "kg*m", "mz": "kg*m"}


@dataclass(frozen=True, eq=False)
class Parameterization:
    """A parameter vector θ = [θ_r; f_v; f_s] and its maps (see the module doc): ``kind`` (one of
    :data:`KINDS`), ``n_joints`` N, the columns' ``names`` (rigid, then ``fv{i}``, ``fs{i}``;
    θ's for ``paper``) and SI ``units``, ``K`` (θ_r = K π, (r, 10 N)), ``B_inertial`` and
    ``B_gravity`` (B_in, B_g, (10 N, r) each), ``body_links`` (the body of each of Pinocchio's
    10-parameter blocks), ``rank_diagonal`` (|R_jj| / |R_00| of the pivoted QR, descending;
    ``base`` and ``split``)."""

    kind: str
    n_joints: int
    names: tuple[str, ...]
    units: tuple[str, ...]
    K: np.ndarray
    B_inertial: np.ndarray
    B_gravity: np.ndarray
    body_links: tuple[str, ...]
    rank_diagonal: np.ndarray | None = None

    @property
    def n_rigid(self) -> int:
        return int(self.K.shape[0])  # r

    @property
    def n(self) -> int:
        return self.n_rigid + 2 * self.n_joints  # p

    @property
    def n_standard(self) -> int:
        return int(self.K.shape[1])  # 10 N

    @property
    def viscous_columns(self) -> tuple[int, ...]:
        return tuple(range(self.n_rigid, self.n_rigid + self.n_joints))  # f_v q̇ per joint

    @property
    def coulomb_columns(self) -> tuple[int, ...]:
        return tuple(range(self.n_rigid + self.n_joints, self.n))  # f_s sgn(q̇) per joint

    @property
    def split(self) -> bool:
        return self.kind != "base"  # inertial and gravity columns apart

    def values(self, pi: np.ndarray, damping: np.ndarray, friction: np.ndarray) -> np.ndarray:
        """θ of standard parameters π (10 N,) and friction coefficients (N,) each."""
        parts = (self.K @ np.asarray(pi, dtype=float), damping, friction)
        return np.concatenate([np.asarray(x, dtype=float) for x in parts])

    def theta_of(self, robot: RobotModel) -> np.ndarray:
        """The robot's own θ (its URDF's numbers)."""
        return self.values(robot.pi, robot.model.damping, robot.model.friction)

    def combination(self, i: int) -> list[tuple[str, str, float]]:
        """Column i as [(link, parameter name, coefficient), …] of standard parameters
        (friction columns: [(joint's child link, "fv" or "fs", 1.0)])."""
        r, N = self.n_rigid, self.n_joints
        if i >= r:
            return [(self.body_links[(i - r) % N], "fv" if i - r < N else "fs", 1.0)]
        return [
            (self.body_links[k // 10], PARAMETER_NAMES[k % 10], float(self.K[i, k]))
            for k in np.flatnonzero(np.abs(self.K[i]) > 1e-15)
        ]

    def describe(self, robot: RobotModel) -> str:
        """One line per column: name = value = combination."""
        theta = self.theta_of(robot)
        lines = [
            f"URDF: {robot.urdf_path or '<string>'}; gravity {robot.gravity:g} m/s² along −z; "
            f"joints {list(robot.joint_names)}",
            f"{self.kind} parameters: {self.n_rigid} rigid (of {self.n_standard} standard) + "
            f"{2 * self.n_joints} friction",
        ]
        for i, name in enumerate(self.names):
            terms = " + ".join(f"{c:.9g}·{link}.{p}" for link, p, c in self.combination(i))
            lines.append(f"  {name:18s} = {theta[i]:.9g} {unit_text(self.units[i])}  = {terms}")
        return "\n".join(lines)

    def to_dict(self, robot: RobotModel) -> dict[str, Any]:
        """JSON-friendly form: counts and each column as its combination."""
        theta, keys = self.theta_of(robot), ("link", "name", "coefficient")
        columns = [
            {
                "name": name,
                "unit": self.units[i],
                "value": float(theta[i]),
                "combination": [dict(zip(keys, t, strict=True)) for t in self.combination(i)],
            }
            for i, name in enumerate(self.names)
        ]
        return {
            "urdf": str(robot.urdf_path) if robot.urdf_path else None,
            "gravity_m_s2": robot.gravity,
            "joints": list(robot.joint_names),
            "kind": self.kind,
            "n_base_rigid": self.n_rigid,
            "n_friction": 2 * self.n_joints,
            "base_parameters": columns,
        }


def random_states(
    robot: RobotModel, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n random (q, q̇, q̈), each (n, N): q uniform within the joint limits (and within ±π, or
    ±1 m for prismatic joints), q̇, q̈ in [−1, 1]."""
    lo, hi = robot.position_limits
    wide = np.array([1.0 if t == "prismatic" else math.pi for t in robot.joint_types])
    finite = np.isfinite(lo) & np.isfinite(hi)
    center = np.where(finite, 0.5 * (np.nan_to_num(lo) + np.nan_to_num(hi)), robot.q_offset)
    lo, hi = np.maximum(lo, center - wide), np.minimum(hi, center + wide)  # ±inf: ±wide
    hi = np.where(hi > lo, hi, lo + 1e-3)
    q = lo + (hi - lo) * rng.random((n, robot.nv))
    return q, rng.uniform(-1, 1, (n, robot.nv)), rng.uniform(-1, 1, (n, robot.nv))


def _stacks(robot: RobotModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(inertial, gravity) stacks of Y_π on random states, each (N n, 10 N)."""
    q, v, a = random_states(robot, n, np.random.default_rng(seed))
    model, data = robot.model, robot.model.createData()
    z = np.zeros(robot.nv)
    Wi, Wg = [], []
    for k in range(n):
        c = robot.config(q[k])
        Yg = np.array(pin.computeJointTorqueRegressor(model, data, c, z, z))
        Wi.append(np.array(pin.computeJointTorqueRegressor(model, data, c, v[k], a[k])) - Yg)
        Wg.append(Yg)
    return np.vstack(Wi), np.vstack(Wg)


def _select(W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(independent columns, K, |R_jj|/|R_00|) of a stack W, columns picked in Pinocchio's
    order where there is a clear gap (else the pivoted choice)."""
    import scipy.linalg as sla

    n_std = W.shape[1]
    norms = np.linalg.norm(W, axis=0)
    acts = norms > ZERO_COLUMN_RTOL * norms.max(initial=0.0)
    nonzero = np.flatnonzero(acts)
    if nonzero.size == 0:
        return np.zeros(0, dtype=np.intp), np.zeros((0, n_std)), np.zeros(0)
    Ws = W[:, nonzero] / norms[nonzero]
    _, Rp, perm = sla.qr(Ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(Rp))
    rel = diag / diag[0]
    r = int(np.count_nonzero(rel > RANK_RTOL))
    _, R0 = sla.qr(Ws, mode="economic")
    keep = np.flatnonzero(np.abs(np.diag(R0)) > RANK_RTOL * diag[0])
    if keep.size != r:  # no clear gap: the pivoted choice
        keep = np.sort(perm[:r])
    independent = nonzero[keep]
    dependent = np.setdiff1d(np.arange(n_std), independent)
    scale_dep = np.where(acts[dependent], norms[dependent], 1.0)
    beta_s = np.linalg.lstsq(Ws[:, keep], W[:, dependent] / scale_dep, rcond=None)[0]
    beta_s[np.abs(beta_s) < BETA_ZERO] = 0.0
    beta = beta_s / norms[independent][:, None] * np.where(acts[dependent], scale_dep, 0.0)
    K = np.zeros((r, n_std))
    K[np.arange(r), independent] = 1.0
    K[:, dependent] = beta
    return independent, K, rel


def base_parameterization(
    robot: RobotModel, *, split: bool = False, seed: int = 0, n_samples: int | None = None
) -> Parameterization:
    """The base parameters of ``robot`` (``split``: gravity-split), found numerically."""
    Wi, Wg = _stacks(robot, n_samples or N_SAMPLES, seed)
    links, n_std, types = robot.body_links, 10 * robot.nv, robot.joint_types
    picks = [_select(Wi), _select(Wg)] if split else [_select(Wi + Wg)]  # (columns, K, rel)
    B = [np.zeros((n_std, sum(p[0].size for p in picks))) for _ in picks]
    start = 0
    for Bk, (cols, _, _) in zip(B, picks, strict=True):
        Bk[cols, start + np.arange(cols.size)] = 1.0
        start += cols.size
    tags = ("", "@g")[: len(picks)]
    std = [(k, tag) for (cols, _, _), tag in zip(picks, tags, strict=True) for k in cols]
    names = [f"{links[k // 10]}.{PARAMETER_NAMES[k % 10]}{suffix}" for k, suffix in std]
    names += [f"{kind}{i + 1}" for kind in ("fv", "fs") for i in range(robot.nv)]
    units = [_UNITS.get(PARAMETER_NAMES[k % 10], "kg*m^2") for k, _ in std]
    units += ["N*s/m" if t == "prismatic" else "N*m*s/rad" for t in types]
    units += ["N" if t == "prismatic" else "N*m" for t in types]
    return Parameterization(
        kind="split" if split else "base",
        n_joints=robot.nv,
        names=tuple(names),
        units=tuple(units),
        K=np.vstack([p[1] for p in picks]),
        B_inertial=B[0],
        B_gravity=B[-1],
        body_links=links,
        rank_diagonal=np.concatenate([p[2] for p in picks]),
    )


def paper_parameterization(robot: RobotModel) -> Parameterization:
    """The paper's θ of a robot of its structure (else UrdfError, saying why)."""
    view = robot.require_paper()
    n_std = view.B.shape[0]
    return Parameterization(
        kind="paper",
        n_joints=2,
        names=THETA_NAMES,
        units=THETA_UNITS,
        K=view.K,
        B_inertial=np.hstack([view.B[:, :3], np.zeros((n_std, 2))]),
        B_gravity=np.hstack([np.zeros((n_std, 3)), view.B[:, 3:]]),
        body_links=robot.body_links,
    )


def parameterization(robot: RobotModel, kind: str | None = None) -> Parameterization:
    """The robot's parameterization of ``kind`` (default: :func:`default_parameterization`);
    ValueError for an unknown kind, UrdfError for ``"paper"`` on another structure."""
    if kind is None:
        return default_parameterization(robot)
    if kind not in KINDS:
        raise ValueError(f"parameterization {kind!r} is not one of {KINDS}")
    if kind == "paper":
        return paper_parameterization(robot)
    return base_parameterization(robot, split=kind == "split")


def default_parameterization(robot: RobotModel) -> Parameterization:
    """The paper's θ for a robot of the paper's structure, else the base parameters."""
    return paper_parameterization(robot) if robot.paper else base_parameterization(robot)


def embedding(source: Parameterization, target: Parameterization) -> np.ndarray:
    """V with θ_target = V θ_source, exact for every θ_source, into a gravity-split target
    (else ValueError, as for different joint counts).

    A split target's inertial columns regroup Pinocchio's inertial regressor and its gravity
    columns the gravity regressor (its K rows turn any π into them), so the source's bodies map
    separately: V_r = K_t,in B_s,in + K_t,g B_s,g; friction maps to itself. For ``paper`` into
    ``split``: Y_split V = Y_θ, V of full column rank, so θ = V⁺ θ_split on that structure."""
    if not target.split or target.n_joints != source.n_joints:
        raise ValueError("the target must be a gravity-split parameterization of the same robot")
    inertial = np.any(target.B_inertial != 0.0, axis=0)
    V = np.zeros((target.n, source.n))
    V[np.flatnonzero(inertial), : source.n_rigid] = target.K[inertial] @ source.B_inertial
    V[np.flatnonzero(~inertial), : source.n_rigid] = target.K[~inertial] @ source.B_gravity
    V[target.n_rigid :, source.n_rigid :] = np.eye(2 * source.n_joints)
    return V
