"""Base parameters of any fixed-base URDF, found numerically from Pinocchio's regressor.

Pinocchio writes inverse dynamics as τ = Y_π(q, q̇, q̈) π, with π the 10 standard parameters of
every body (the child link of each joint, with every link fixed to it), in Pinocchio's order
and about the joint's frame:

    π_j = [m, mx, my, mz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]   (first moment m·c, inertia about the
                                                         joint frame's origin)

Many columns of Y_π are zero or combinations of others for every motion, so π cannot be
identified; the *base parameters* θ_b = K π are the identifiable combinations, with
Y_π π = Y_b θ_b and Y_b = Y_π E (E selects r columns of Y_π). They are found here, never typed
in, from a stack W of Y_π on random states (:func:`base_parameters`):

1. The numerical rank r of W by QR with column pivoting (``scipy.linalg.qr(pivoting=True)``)
   of W with unit-norm columns, against :data:`RANK_RTOL`.
2. The independent columns, picked in Pinocchio's order: column j is kept if it is not a
   combination of the kept columns before it (|R_jj| of an unpivoted QR above the same
   tolerance). Each dependent parameter is then regrouped into earlier ones, as in the
   classical derivation: for a planar arm the first base parameter of the arm is
   arm.Iyy + a1² drum.m ("ZZ1R"). If this greedy count disagrees with r (no gap between
   genuine and rounding-level diagonal entries) the pivoted choice is used.
3. β from W_D = W_I β by least squares; K = [I | β] (in π's order), E = the kept columns.

Friction adds one viscous (q̇_i) and one Coulomb (sgn q̇_i) column per joint, from
``<dynamics damping friction>`` (Pinocchio's ``model.damping``, ``model.friction``); the full
base vector is θ_b = [K π, f_v1 … f_vN, f_s1 … f_sN].

The rank depends on gravity's direction (a gravity-only first moment is identifiable only under
gravity), not on its magnitude; K does not depend on g at all. A URDF cannot set gravity: it
is an argument of :func:`load_urdf`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import JointStructureError, NonPhysicalParameterError, UrdfError, UrdfParseError
from ..params import coulomb_sign

__all__ = [
    "PARAMETER_NAMES",
    "RANK_RTOL",
    "BaseParameters",
    "UrdfRobot",
    "base_parameters",
    "gravity_vector",
    "inertia_from_parameters",
    "load_urdf",
    "parameters_from_inertia",
    "random_states",
    "transform_parameters",
]

PARAMETER_NAMES: tuple[str, ...] = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
"""Pinocchio's 10 standard parameters of a body, in its order (``Inertia.toDynamicParameters``)."""

RANK_RTOL = 1e-9
"""Relative tolerance of the numerical rank, on |R_jj| / |R_00| of W with unit-norm columns.

Derivation: an entry of Y_π is a sum of products along the chain, computed with a relative error
of a few hundred ε (ε = 2.2e-16) at most for the chains handled here, so a column that is
exactly a combination of others leaves |R_jj| of order √(rows) · 100 ε ≈ 1e-13 · √(rows) relative
(measured: ≤ 3e-14 on the shipped robots and 4-joint random trees, tests/test_base_params.py).
A genuine base parameter leaves |R_jj| of the order of the smallest relative lever of the robot
(e.g. a 1 mm offset on a 1 m arm gives ~1e-3, measured ≥ 1e-3 on the shipped robots). 1e-9 sits
in the gap, four decades above rounding; a combination weaker than that (a lever below ~1 nm per
metre of arm) is treated as not identifiable."""

BETA_ZERO = 1e-11
"""Coefficients of the unit-norm-column regrouping |β_s| below this are rounding, set to 0."""

N_SAMPLES = 40
"""Random states in the rank stack W: 40 N rows for 10 N columns."""

_ALLOWED = ("revolute", "prismatic", "fixed")


# --- loading ---------------------------------------------------------------------------------


def gravity_vector(gravity: float | Sequence[float]) -> np.ndarray:
    """Gravity as a 3-vector [m/s²]: a magnitude g > 0 means (0, 0, −g) (world z up).

    Raises:
        NonPhysicalParameterError: not finite, a magnitude <= 0 or not 3 components.
    """
    if isinstance(gravity, int | float):
        if not math.isfinite(gravity) or gravity <= 0:
            raise NonPhysicalParameterError(
                f"gravity = {gravity!r} m/s² must be a positive magnitude (lunar 1.65, Mars "
                "3.721, Earth 9.80665) or a 3-vector",
                "gravity",
                gravity,
            )
        return np.array([0.0, 0.0, -float(gravity)])
    g = np.asarray(gravity, dtype=float).reshape(-1)
    if g.size != 3 or not np.all(np.isfinite(g)):
        raise NonPhysicalParameterError(
            f"gravity = {gravity!r} must be a magnitude [m/s²] or 3 finite components",
            "gravity",
            gravity,
        )
    return g


@dataclass(frozen=True, eq=False)
class UrdfRobot:
    """A fixed-base URDF of revolute and prismatic joints in Pinocchio (serial chain or tree).

    Attributes:
        model: Pinocchio model, gravity set.
        gravity: Gravity vector in the world frame [m/s²], shape (3,).
        urdf_path: The file (``None`` if loaded from a string).
        urdf_text: The XML text.
        joint_names: Actuated joints in Pinocchio's order (q1 … qN).
        joint_types: ``"revolute"`` or ``"prismatic"`` per joint.
        body_links: The child link of each joint: the name of its 10 standard parameters.
        pi: Standard parameters of every body (all fixed links merged), shape (10 N,).
        effort_limit: ``<limit effort>`` [N·m or N], shape (N,).
        velocity_limit: ``<limit velocity>`` [rad/s or m/s], shape (N,).
        position_limits: (lower, upper) [rad or m], each shape (N,).
        link_inertials: Each link's ``<inertial>`` as its 10 parameters in the link's own frame.
    """

    model: pin.Model
    gravity: np.ndarray
    urdf_path: Path | None
    urdf_text: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    body_links: tuple[str, ...]
    pi: np.ndarray
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    position_limits: tuple[np.ndarray, np.ndarray]
    link_inertials: dict[str, np.ndarray] = field(repr=False)

    @property
    def nv(self) -> int:
        """Number of joints N."""
        return int(self.model.nv)

    @property
    def name(self) -> str:
        """The URDF file's name, or ``"<string>"``."""
        return self.urdf_path.name if self.urdf_path is not None else "<string>"

    def link_frame(self, link: str) -> tuple[int, pin.SE3]:
        """(body index 0 … N−1, placement of the link's frame in that joint's frame).

        Raises:
            UrdfError: no such link, or a link fixed to the world (it never moves).
        """
        if not self.model.existFrame(link, pin.FrameType.BODY):
            raise UrdfError(
                f"there is no link named {link!r}; links: {sorted(self.link_inertials)}",
                self.urdf_path,
            )
        frame = self.model.frames[self.model.getFrameId(link, pin.FrameType.BODY)]
        if frame.parentJoint == 0:
            raise UrdfError(
                f"link {link!r} is fixed to the world: its parameters never act on a joint",
                self.urdf_path,
            )
        return int(frame.parentJoint) - 1, pin.SE3(frame.placement)

    def with_link_parameters(self, link: str, params: np.ndarray) -> UrdfRobot:
        """The same robot with one link's 10 parameters (in its own frame) replaced."""
        body, placement = self.link_frame(link)
        old = self.link_inertials.get(link, np.zeros(10))
        delta = transform_parameters(placement, np.asarray(params, float) - old)
        model = self.model.copy()
        new_pi = parameters_from_inertia(model.inertias[body + 1]) + delta
        model.inertias[body + 1] = inertia_from_parameters(new_pi)
        pi = self.pi.copy()
        pi[10 * body : 10 * body + 10] = new_pi
        inertials = dict(self.link_inertials)
        inertials[link] = np.asarray(params, float).copy()
        return _replace(self, model=model, pi=pi, link_inertials=inertials)

    def with_gravity(self, gravity: float | Sequence[float]) -> UrdfRobot:
        """The same robot under another gravity (magnitude along −z, or a vector) [m/s²]."""
        g = gravity_vector(gravity)
        model = self.model.copy()
        model.gravity.linear = g
        return _replace(self, model=model, gravity=g)


def _replace(robot: UrdfRobot, **changes: Any) -> UrdfRobot:
    import dataclasses

    return dataclasses.replace(robot, **changes)


def parameters_from_inertia(inertia: pin.Inertia) -> np.ndarray:
    """Pinocchio's 10 parameters of an ``Inertia``."""
    return np.array(inertia.toDynamicParameters(), dtype=float)


def inertia_from_parameters(params: np.ndarray) -> pin.Inertia:
    """An ``Inertia`` from 10 parameters; m = 0 gives the zero inertia (h and I must be 0)."""
    p = np.asarray(params, dtype=float)
    if p[0] == 0.0:
        return pin.Inertia.Zero()
    return pin.Inertia.FromDynamicParameters(p)


def transform_parameters(placement: pin.SE3, params: np.ndarray) -> np.ndarray:
    """The 10 parameters of a body given in frame B, expressed in frame A (placement = ᴬM_B).

    Linear in the parameters (any values, physical or not): m' = m, h' = R h + m p and, with
    S(x) = |x|² 1 − x xᵀ, I' = R I Rᵀ + 2(p·Rh) 1 − (Rh pᵀ + p (Rh)ᵀ) + m S(p).
    """
    p = np.asarray(params, dtype=float)
    R = np.array(placement.rotation)
    t = np.array(placement.translation)
    m, h = p[0], p[1:4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = p[4:]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    Rh = R @ h
    I2 = (
        R @ inertia @ R.T
        + 2.0 * float(t @ Rh) * np.eye(3)
        - (np.outer(Rh, t) + np.outer(t, Rh))
        + m * (float(t @ t) * np.eye(3) - np.outer(t, t))
    )
    out = np.empty(10)
    out[0] = m
    out[1:4] = Rh + m * t
    out[4:] = (I2[0, 0], I2[0, 1], I2[1, 1], I2[0, 2], I2[1, 2], I2[2, 2])
    return out


def load_urdf(
    urdf: str | Path | None = None,
    gravity: float | Sequence[float] = 1.65,
    *,
    urdf_string: str | None = None,
) -> UrdfRobot:
    """Load any fixed-base URDF of revolute and prismatic joints (chain or tree).

    Args:
        urdf: URDF file (the shipped ``urdf/rassor.urdf`` if ``None`` and no ``urdf_string``).
        gravity: Magnitude along the world's −z [m/s²] (default lunar 1.65), or a 3-vector.
        urdf_string: URDF XML text instead of a file.

    Raises:
        UrdfParseError: missing, unreadable or malformed file.
        JointStructureError: a ``continuous``, floating or planar joint, or no actuated joint.
        NonPhysicalParameterError: bad gravity, or a negative or non-numeric mass.
    """
    g = gravity_vector(gravity)
    path, text = _read(urdf, urdf_string)
    root = _parse(text, path)
    joints = _check_joints(root, path)
    try:
        model = pin.buildModelFromXML(text)
    except Exception as exc:  # Pinocchio raises bare RuntimeError/ValueError
        raise UrdfParseError(f"Pinocchio could not build a model from it: {exc}", path) from exc
    model.gravity.linear = g
    names = tuple(str(model.names[j]) for j in range(1, model.njoints))
    types = tuple(joints[n][0] for n in names)
    bodies = tuple(joints[n][1] for n in names)
    pi = np.concatenate(
        [parameters_from_inertia(model.inertias[j]) for j in range(1, model.njoints)]
    )
    return UrdfRobot(
        model=model,
        gravity=g,
        urdf_path=path,
        urdf_text=text,
        joint_names=names,
        joint_types=types,
        body_links=bodies,
        pi=pi,
        effort_limit=np.array(model.effortLimit, dtype=float),
        velocity_limit=np.array(model.velocityLimit, dtype=float),
        position_limits=(
            np.array(model.lowerPositionLimit, dtype=float),
            np.array(model.upperPositionLimit, dtype=float),
        ),
        link_inertials=_link_inertials(root, path),
    )


def _read(urdf: str | Path | None, urdf_string: str | None) -> tuple[Path | None, str]:
    if urdf_string is not None:
        return None, urdf_string
    if urdf is None:
        from ..model.loading import urdf_path

        path = urdf_path()
    else:
        path = Path(urdf)
    if not path.is_file():
        raise UrdfParseError("no such file; give the path of a .urdf file", path)
    try:
        return path, path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UrdfParseError(f"cannot be read as UTF-8 text ({exc})", path) from exc


def _parse(text: str, path: Path | None) -> ET.Element:
    """The URDF's root element (the model layer's parser and its refusals)."""
    from ..model.validation import parse_xml

    return parse_xml(text, path)


def _check_joints(root: ET.Element, path: Path | None) -> dict[str, tuple[str, str]]:
    """Actuated joint name → (type, child link); refuses what Pinocchio's nq ≠ nv would need."""
    out: dict[str, tuple[str, str]] = {}
    for joint in root.iter("joint"):
        jtype, name = joint.get("type", ""), joint.get("name", "?")
        if jtype == "continuous":
            raise JointStructureError(
                f"joint {name!r} is `continuous`: Pinocchio gives it nq = 2 (cos, sin) and "
                'nv = 1; make it type="revolute" with <limit lower="-3.1416" upper="3.1416" '
                "effort=... velocity=...> (or wider limits)",
                path,
                (name,),
            )
        if jtype not in _ALLOWED:
            raise JointStructureError(
                f"joint {name!r} is {jtype!r}; only revolute, prismatic and fixed joints of a "
                "fixed-base robot are handled: make it fixed, or split it into revolute and "
                "prismatic joints",
                path,
                (name,),
            )
        if jtype != "fixed":
            child = joint.find("child")
            out[name] = (jtype, child.get("link", "?") if child is not None else "?")
    if not out:
        raise JointStructureError("has no revolute or prismatic joint", path, ())
    return out


def _link_inertials(root: ET.Element, path: Path | None) -> dict[str, np.ndarray]:
    """Every link's ``<inertial>`` as 10 parameters in the link's frame (zeros without one)."""
    return {
        link.get("name", "?"): _inertial_params(link.get("name", "?"), link.find("inertial"), path)
        for link in root.iter("link")
    }


def _number(el: ET.Element | None, key: str, link: str, path: Path | None) -> float:
    raw = el.get(key) if el is not None else None
    if raw is None:
        return 0.0
    try:
        return float(raw)
    except ValueError:
        raise NonPhysicalParameterError(
            f"{path or '<string>'}: link {link!r}: {key}={raw!r} is not a number",
            f"{link}.{key}",
            raw,
        ) from None


def _inertial_params(link: str, inertial: ET.Element | None, path: Path | None) -> np.ndarray:
    if inertial is None:
        return np.zeros(10)
    mass = _number(inertial.find("mass"), "value", link, path)
    if not math.isfinite(mass) or mass < 0:
        raise NonPhysicalParameterError(
            f"{path or '<string>'}: link {link!r}: mass {mass} kg must be >= 0 and finite",
            f"{link}.mass",
            mass,
        )
    origin = inertial.find("origin")
    xyz = [
        float(v) for v in ((origin.get("xyz") if origin is not None else None) or "0 0 0").split()
    ]
    rpy = [
        float(v) for v in ((origin.get("rpy") if origin is not None else None) or "0 0 0").split()
    ]
    el = inertial.find("inertia")
    ixx, ixy, ixz, iyy, iyz, izz = (
        _number(el, k, link, path) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    )
    Ic = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    R = pin.rpy.rpyToMatrix(*rpy)
    com = np.zeros(10)
    com[0] = mass
    com[4:] = parameters_from_inertia(pin.Inertia(1.0, np.zeros(3), R @ Ic @ R.T))[4:]
    return transform_parameters(pin.SE3(np.eye(3), np.array(xyz)), com)


# --- base parameters ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The base parameters of a robot: θ_b = [K π, f_v, f_s], Y_π π = (Y_π E) (K π).

    Attributes:
        robot: The robot they were found for.
        E: Selection matrix, shape (10 N, r): Y_b(rigid) = Y_π E (a 0/1 column selection).
        K: Combination matrix, shape (r, 10 N): rigid base parameters = K π; K E = I.
        independent: Indices into π of the selected columns (E's nonzero rows), shape (r,).
        n_base_rigid: r.
        n_friction: 2 N (one viscous and one Coulomb column per joint).
        theta: The URDF's own θ_b, shape (r + 2 N,).
        names: One name per entry of θ_b: the leading standard parameter ("arm.Iyy"), then
            ``fv{i}``, ``fs{i}``.
        rank_diagonal: |R_jj| / |R_00| of the pivoted QR (unit-norm columns), descending.
        n_standard: 10 N.
    """

    robot: UrdfRobot
    E: np.ndarray
    K: np.ndarray
    independent: np.ndarray
    n_base_rigid: int
    n_friction: int
    theta: np.ndarray
    names: tuple[str, ...]
    rank_diagonal: np.ndarray

    @property
    def n_base(self) -> int:
        """r + 2 N."""
        return self.n_base_rigid + self.n_friction

    @property
    def n_standard(self) -> int:
        """10 N."""
        return int(self.K.shape[1])

    def standard_name(self, k: int) -> tuple[str, str]:
        """(link, parameter name) of π's entry k."""
        return self.robot.body_links[k // 10], PARAMETER_NAMES[k % 10]

    def combination(self, i: int) -> list[tuple[str, str, float]]:
        """Base parameter i as [(link, parameter name, coefficient), …] of standard parameters
        (friction entries: [(joint's child link, "fv" or "fs", 1.0)])."""
        r = self.n_base_rigid
        if i < r:
            return [
                (*self.standard_name(int(k)), float(self.K[i, k]))
                for k in np.flatnonzero(self.K[i])
            ]
        j = (i - r) % self.robot.nv
        kind = "fv" if i - r < self.robot.nv else "fs"
        return [(self.robot.body_links[j], kind, 1.0)]

    def from_standard(
        self, pi: np.ndarray, damping: np.ndarray | None = None, friction: np.ndarray | None = None
    ) -> np.ndarray:
        """θ_b of standard parameters π (and friction; the URDF's own if omitted)."""
        fv = np.asarray(self.robot.model.damping if damping is None else damping, dtype=float)
        fs = np.asarray(self.robot.model.friction if friction is None else friction, dtype=float)
        return np.concatenate([self.K @ np.asarray(pi, dtype=float), fv, fs])

    def friction_columns(self, dq: np.ndarray, out: np.ndarray) -> None:
        """Write the friction columns [diag(q̇) | diag(sgn q̇)] into ``out`` (N, 2N)."""
        n = self.robot.nv
        out[:] = 0.0
        idx = np.arange(n)
        out[idx, idx] = dq
        out[idx, n + idx] = coulomb_sign(dq)

    def describe(self) -> str:
        """One line per base parameter: name = value = combination."""
        lines = [
            f"URDF: {self.robot.urdf_path or '<string>'}; gravity {self.robot.gravity.tolist()} "
            f"m/s²; joints {list(self.robot.joint_names)}",
            f"{self.n_base_rigid} rigid base parameters (of {self.n_standard} standard) + "
            f"{self.n_friction} friction",
        ]
        for i, name in enumerate(self.names):
            terms = " + ".join(f"{c:.9g}·{link}.{p}" for link, p, c in self.combination(i))
            lines.append(f"  {name:18s} = {self.theta[i]:.9g}  = {terms}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form: counts and each base parameter as its combination."""
        return {
            "urdf": str(self.robot.urdf_path) if self.robot.urdf_path else None,
            "gravity_m_s2": self.robot.gravity.tolist(),
            "joints": list(self.robot.joint_names),
            "n_base_rigid": self.n_base_rigid,
            "n_friction": self.n_friction,
            "base_parameters": [
                {
                    "name": name,
                    "value": float(self.theta[i]),
                    "combination": [
                        {"link": link, "name": p, "coefficient": c}
                        for link, p, c in self.combination(i)
                    ],
                }
                for i, name in enumerate(self.names)
            ],
        }


def random_states(
    robot: UrdfRobot, n: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n random (q, q̇, q̈), each shape (n, N): q uniform within the joint limits (within ±π
    for revolute and ±1 m for prismatic joints where the limits are wider), q̇, q̈ in [−1, 1]."""
    lo, hi = robot.position_limits
    wide = np.array([math.pi if t == "revolute" else 1.0 for t in robot.joint_types])
    lo = np.where(np.isfinite(lo), np.maximum(lo, -wide), -wide)
    hi = np.where(np.isfinite(hi), np.minimum(hi, wide), wide)
    hi = np.where(hi > lo, hi, lo + 1e-3)
    N = robot.nv
    q = lo + (hi - lo) * rng.random((n, N))
    return q, rng.uniform(-1, 1, (n, N)), rng.uniform(-1, 1, (n, N))


def regressor_stack(robot: UrdfRobot, n_samples: int | None = None, seed: int = 0) -> np.ndarray:
    """W: Pinocchio's Y_π on random states stacked, shape (N · n_samples, 10 N)."""
    n = n_samples or N_SAMPLES
    q, v, a = random_states(robot, n, np.random.default_rng(seed))
    data = robot.model.createData()
    return np.vstack(
        [pin.computeJointTorqueRegressor(robot.model, data, q[k], v[k], a[k]) for k in range(n)]
    )


def base_parameters(
    robot: UrdfRobot, *, seed: int = 0, n_samples: int | None = None
) -> BaseParameters:
    """The base parameters of ``robot`` (see the module doc for the method)."""
    import scipy.linalg as sla

    W = regressor_stack(robot, n_samples, seed)
    norms = np.linalg.norm(W, axis=0)
    nonzero = np.flatnonzero(norms > 0)
    Ws = W[:, nonzero] / norms[nonzero]
    _, Rp, _ = sla.qr(Ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(Rp))
    rel = diag / diag[0]
    r = int(np.count_nonzero(rel > RANK_RTOL))
    _, R0 = sla.qr(Ws, mode="economic")
    keep_local = np.flatnonzero(np.abs(np.diag(R0)) > RANK_RTOL * diag[0])
    if keep_local.size != r:  # no clear gap: fall back to the pivoted choice
        _, _, perm = sla.qr(Ws, mode="economic", pivoting=True)
        keep_local = np.sort(perm[:r])
    independent = nonzero[keep_local]
    dependent = np.setdiff1d(np.arange(W.shape[1]), independent)
    beta_s = np.linalg.lstsq(
        Ws[:, keep_local],
        W[:, dependent] / np.where(norms[dependent] > 0, norms[dependent], 1.0),
        rcond=None,
    )[0]
    beta_s[np.abs(beta_s) < BETA_ZERO] = 0.0
    scale_dep = np.where(norms[dependent] > 0, norms[dependent], 0.0)
    beta = beta_s / norms[independent][:, None] * scale_dep[None, :]
    n_std = W.shape[1]
    K = np.zeros((r, n_std))
    K[np.arange(r), independent] = 1.0
    K[:, dependent] = beta
    E = np.zeros((n_std, r))
    E[independent, np.arange(r)] = 1.0
    N = robot.nv
    names = tuple(
        [f"{robot.body_links[k // 10]}.{PARAMETER_NAMES[k % 10]}" for k in independent]
        + [f"fv{i + 1}" for i in range(N)]
        + [f"fs{i + 1}" for i in range(N)]
    )
    theta = np.concatenate(
        [
            K @ robot.pi,
            np.asarray(robot.model.damping, float),
            np.asarray(robot.model.friction, float),
        ]
    )
    return BaseParameters(
        robot=robot,
        E=E,
        K=K,
        independent=independent,
        n_base_rigid=r,
        n_friction=2 * N,
        theta=theta,
        names=names,
        rank_diagonal=rel,
    )
