"""The one robot type: any fixed-base URDF in Pinocchio, with its payload links.

Joint coordinates. Everything above the model layer works with one real coordinate per
joint, q ∈ ℝᴺ (N = Pinocchio's ``nv``): the angle of a revolute or ``continuous`` joint [rad],
the displacement of a prismatic one [m], in Pinocchio's joint order. A ``continuous`` joint's
angle is unbounded (it is never wrapped); Pinocchio's own configuration of it is (cos, sin)
(nq = 2), which :meth:`RobotModel.config` builds for every Pinocchio call. ``q_offset`` shifts
the zero: q = q_urdf + q_offset (e.g. the paper's convention on a URDF that hangs at zero).

Payload links are fixed links whose inertial parameters change or are unknown (regolith in a
drum, soil in a bucket, a tool at a flange). Each is carried by one moving body (the joint it
is fixed to); its mass can be set (:meth:`RobotModel.with_payload_masses`), the centre of mass
kept and the inertia scaled with the mass.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import NonPhysicalParameterError, UrdfError
from .inertia import inertia_from_parameters, parameters_from_inertia, transform_parameters

if TYPE_CHECKING:
    from .paper_view import PaperView

__all__ = ["JOINT_UNITS", "JointInfo", "PayloadLink", "RobotModel"]

JOINT_UNITS = {"revolute": "rad", "continuous": "rad", "prismatic": "m"}
"""Unit of a joint's coordinate, by type."""


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint.

    Attributes:
        name: As in the URDF.
        type: ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
        index: Pinocchio's joint id (1 … N).
        idx_q: First index into Pinocchio's configuration (2 entries for ``continuous``).
        idx_v: Index into q̇ (and into this library's q).
        child_link: The link it moves (the body's name).
    """

    name: str
    type: str
    index: int
    idx_q: int
    idx_v: int
    child_link: str

    @property
    def unit(self) -> str:
        """``"rad"`` or ``"m"``."""
        return JOINT_UNITS[self.type]


@dataclass(frozen=True, eq=False)
class PayloadLink:
    """A fixed link whose mass changes or is estimated.

    Attributes:
        name: The link's name.
        body: Pinocchio id of the joint whose body carries it.
        placement: The link frame in that joint's frame.
        nominal: The URDF's 10 parameters of the link, in its own frame (zeros if it has no
            ``<inertial>``).
    """

    name: str
    body: int
    placement: pin.SE3
    nominal: np.ndarray

    @property
    def mass(self) -> float:
        """The URDF's mass of the link [kg]."""
        return float(self.nominal[0])

    def per_kg(self) -> np.ndarray:
        """Parameters per kilogram in the body's joint frame (linear in the mass: centre of
        mass kept, inertia scaled; a massless link is a point at its frame's origin)."""
        if self.nominal[0] > 0:
            unit = self.nominal / self.nominal[0]
        else:
            unit = np.zeros(10)
            unit[0] = 1.0
        return transform_parameters(self.placement, unit)

    def body_parameters(self, mass: float) -> np.ndarray:
        """The link's parameters with ``mass`` kg, in the body's joint frame."""
        return mass * self.per_kg()


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A validated fixed-base robot in Pinocchio (any URDF; see the module doc).

    Attributes:
        model: Pinocchio model, gravity (0, 0, −g).
        visual_model, collision_model: Geometry (``None`` if loaded without it).
        urdf_path: The file (``None`` if loaded from a string).
        urdf_text: The XML text as loaded.
        gravity: Magnitude g along the world's −z [m/s²].
        q_offset: q = q_urdf + q_offset per joint, shape (N,).
        joints: The actuated joints in Pinocchio's order.
        payloads: The payload links.
        ignored: URDF elements that carry no dynamics and were ignored (``<transmission>``,
            ``<gazebo>``, ``<ros2_control>``), as ``"tag name"`` strings.
        notes: What loading did that a user should know (geometry skipped, …).
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    collision_model: pin.GeometryModel | None
    urdf_path: Path | None
    urdf_text: str
    gravity: float
    q_offset: np.ndarray
    joints: tuple[JointInfo, ...]
    payloads: tuple[PayloadLink, ...] = ()
    ignored: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default=(), repr=False)

    # --- sizes and names ------------------------------------------------------------------

    @property
    def nv(self) -> int:
        """Number of joint coordinates N."""
        return int(self.model.nv)

    @property
    def n_joints(self) -> int:
        """N (the same as :attr:`nv`)."""
        return int(self.model.nv)

    @property
    def name(self) -> str:
        """The URDF file's name, or ``"<string>"``."""
        return self.urdf_path.name if self.urdf_path is not None else "<string>"

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def joint_types(self) -> tuple[str, ...]:
        return tuple(j.type for j in self.joints)

    @property
    def joint_units(self) -> tuple[str, ...]:
        return tuple(j.unit for j in self.joints)

    @property
    def body_links(self) -> tuple[str, ...]:
        """The child link of each joint (the name of its body's parameters)."""
        return tuple(j.child_link for j in self.joints)

    @property
    def payload_links(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.payloads)

    @property
    def has_continuous(self) -> bool:
        return any(j.type == "continuous" for j in self.joints)

    @property
    def gravity_vector(self) -> np.ndarray:
        """(0, 0, −g) [m/s²]."""
        return np.array([0.0, 0.0, -self.gravity])

    # --- limits (this library's coordinates) ------------------------------------------------

    @property
    def effort_limit(self) -> np.ndarray:
        """``<limit effort>`` per joint [N·m or N], shape (N,)."""
        return np.array(self.model.effortLimit, dtype=float)

    @property
    def velocity_limit(self) -> np.ndarray:
        """``<limit velocity>`` per joint [rad/s or m/s], shape (N,)."""
        return np.array(self.model.velocityLimit, dtype=float)

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) per joint [rad or m]; ±inf for ``continuous`` joints."""
        lo = np.empty(self.nv)
        hi = np.empty(self.nv)
        for j in self.joints:
            if j.type == "continuous":
                lo[j.idx_v], hi[j.idx_v] = -math.inf, math.inf
            else:
                lo[j.idx_v] = float(self.model.lowerPositionLimit[j.idx_q])
                hi[j.idx_v] = float(self.model.upperPositionLimit[j.idx_q])
        return lo + self.q_offset, hi + self.q_offset

    # --- configurations ---------------------------------------------------------------------

    @functools.cached_property
    def _config_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(idx_q of plain joints, their idx_v, (idx_q, idx_v) rows of continuous joints)."""
        plain = [(j.idx_q, j.idx_v) for j in self.joints if j.type != "continuous"]
        cont = [(j.idx_q, j.idx_v) for j in self.joints if j.type == "continuous"]
        pq = np.array([p[0] for p in plain], dtype=np.intp)
        pv = np.array([p[1] for p in plain], dtype=np.intp)
        return pq, pv, np.array(cont, dtype=np.intp).reshape(-1, 2)

    @property
    def config_map(self) -> np.ndarray:
        """Per joint (idx_q, idx_v, continuous flag), shape (N, 3), for compiled kernels."""
        return np.array(
            [(j.idx_q, j.idx_v, int(j.type == "continuous")) for j in self.joints],
            dtype=np.int64,
        )

    def config(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio's configuration (nq,) of joint coordinates q (N,) [rad or m]."""
        q = np.asarray(q, dtype=float)
        out = np.empty(self.model.nq) if out is None else out
        pq, pv, cont = self._config_map
        out[pq] = q[pv] - self.q_offset[pv]
        if cont.size:
            a = q[cont[:, 1]] - self.q_offset[cont[:, 1]]
            out[cont[:, 0]] = np.cos(a)
            out[cont[:, 0] + 1] = np.sin(a)
        return out

    def configs(self, q: np.ndarray) -> np.ndarray:
        """:meth:`config` of many rows, (n, N) → (n, nq)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.nv)
        out = np.empty((q.shape[0], self.model.nq))
        pq, pv, cont = self._config_map
        out[:, pq] = q[:, pv] - self.q_offset[pv]
        if cont.size:
            a = q[:, cont[:, 1]] - self.q_offset[cont[:, 1]]
            out[:, cont[:, 0]] = np.cos(a)
            out[:, cont[:, 0] + 1] = np.sin(a)
        return out

    def coordinates(self, config: np.ndarray) -> np.ndarray:
        """Joint coordinates (N,) of a Pinocchio configuration (continuous angles in (−π, π]
        before the offset: unwrap a series with ``np.unwrap``)."""
        c = np.asarray(config, dtype=float)
        q = np.empty(self.nv)
        pq, pv, cont = self._config_map
        q[pv] = c[pq]
        if cont.size:
            q[cont[:, 1]] = np.arctan2(c[cont[:, 0] + 1], c[cont[:, 0]])
        return q + self.q_offset

    def neutral(self) -> np.ndarray:
        """q of Pinocchio's neutral configuration (zeros before the offset)."""
        return self.q_offset.copy()

    # --- parameters -------------------------------------------------------------------------

    @property
    def pi(self) -> np.ndarray:
        """Pinocchio's 10 standard parameters of every body, shape (10 N,)."""
        return np.concatenate(
            [parameters_from_inertia(self.model.inertias[j]) for j in range(1, self.model.njoints)]
        )

    def payload(self, link: str) -> PayloadLink:
        """The payload link called ``link``.

        Raises:
            UrdfError: no such payload link (the message lists them).
        """
        for p in self.payloads:
            if p.name == link:
                return p
        raise UrdfError(
            f"{link!r} is not a payload link of this robot (payload links: "
            f"{list(self.payload_links) or 'none'}); name it with --payload-link / "
            "[robot] payload_links",
            self.urdf_path,
        )

    def payload_masses(self) -> dict[str, float]:
        """Each payload link's mass in this model [kg]."""
        return {p.name: p.mass for p in self.payloads}

    def empty_parameters(self) -> np.ndarray:
        """π with every payload link's mass set to 0, shape (10 N,)."""
        pi = self.pi
        for p in self.payloads:
            s = 10 * (p.body - 1)
            pi[s : s + 10] -= p.body_parameters(p.mass)
        return pi

    def with_payload_masses(self, masses: Mapping[str, float]) -> RobotModel:
        """The same robot with the named payload links' masses set [kg] (each link's centre of
        mass kept, its inertia scaled).

        Raises:
            NonPhysicalParameterError: a negative or non-finite mass.
            UrdfError: an unknown payload link.
        """
        model = self.model.copy()
        payloads = list(self.payloads)
        for link, m in masses.items():
            if isinstance(m, bool) or not (isinstance(m, int | float) and math.isfinite(m)):
                raise NonPhysicalParameterError(
                    f"payload mass of {link!r} = {m!r} kg must be a finite number", link, m
                )
            if m < 0:
                raise NonPhysicalParameterError(
                    f"payload mass of {link!r} = {m!r} kg must be >= 0", link, m
                )
            p = self.payload(link)
            body = model.inertias[p.body].toDynamicParameters()
            body = body - p.body_parameters(p.mass) + p.body_parameters(float(m))
            model.inertias[p.body] = inertia_from_parameters(body)
            scale = (float(m) / p.mass) if p.mass > 0 else 0.0
            nominal = p.nominal * scale if p.mass > 0 else float(m) * _unit_point()
            payloads[payloads.index(p)] = PayloadLink(p.name, p.body, p.placement, nominal)
        return _replace(self, model=model, payloads=tuple(payloads))

    def with_gravity(self, gravity: float) -> RobotModel:
        """The same robot under another gravity magnitude [m/s²]."""
        from .loading import check_gravity

        check_gravity(gravity)
        model = self.model.copy()
        model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))
        return _replace(self, model=model, gravity=float(gravity))

    # --- the paper's θ ----------------------------------------------------------------------

    @functools.cached_property
    def _paper(self) -> tuple[PaperView | None, Exception | None]:
        from ..exceptions import UrdfError as _E
        from .paper_view import paper_view

        try:
            return paper_view(self), None
        except _E as exc:
            return None, exc

    @property
    def paper(self) -> PaperView | None:
        """The paper's 9-parameter θ view of this robot (known constants, θ's map), or
        ``None`` when the robot does not have the paper's structure (two parallel revolute
        joints in a vertical plane, centres of mass on the arm's line)."""
        return self._paper[0]

    def require_paper(self) -> PaperView:
        """:attr:`paper`, or the structure error that says why the robot does not fit it."""
        view, exc = self._paper
        if view is None:
            assert exc is not None
            raise exc
        return view


def _unit_point() -> np.ndarray:
    p = np.zeros(10)
    p[0] = 1.0
    return p


def _replace(robot: RobotModel, **changes: object) -> RobotModel:
    """A copy with fields changed (the cached paper view is recomputed)."""
    fields = {
        k: getattr(robot, k)
        for k in (
            "model",
            "visual_model",
            "collision_model",
            "urdf_path",
            "urdf_text",
            "gravity",
            "q_offset",
            "joints",
            "payloads",
            "ignored",
            "notes",
        )
    }
    fields.update(changes)
    return RobotModel(**fields)  # type: ignore[arg-type]


def payload_links_from(
    model: pin.Model, links: Sequence[str], path: Path | None
) -> tuple[PayloadLink, ...]:
    """The payload links of a model: each a link fixed (directly or through fixed joints) to a
    moving body.

    Raises:
        UrdfError: an unknown link, one fixed to the world, or one that moves on its own.
    """
    out = []
    for link in links:
        if not model.existFrame(link, pin.FrameType.BODY):
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            raise UrdfError(
                f"there is no link named {link!r} to hold a payload; links: {bodies}", path
            )
        frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        if frame.parentJoint == 0:
            raise UrdfError(
                f"payload link {link!r} is fixed to the world: its mass never acts on a joint; "
                "name a link carried by a moving joint",
                path,
            )
        if any(model.names[j] == link for j in range(1, model.njoints)) or _moves(model, link):
            raise UrdfError(
                f"payload link {link!r} is the child of a moving joint; a payload is a fixed "
                "link (fix it to the drum, bucket or flange with a fixed joint)",
                path,
            )
        inertia = _fixed_link_inertia(model, frame)
        nominal = transform_parameters(frame.placement.inverse(), parameters_from_inertia(inertia))
        out.append(PayloadLink(link, int(frame.parentJoint), frame.placement, nominal))
    return tuple(out)


def _moves(model: pin.Model, link: str) -> bool:
    """Whether ``link`` is the child link of a moving joint (the first body frame of it)."""
    fid = model.getFrameId(link, pin.FrameType.BODY)
    frame = model.frames[fid]
    parent = getattr(frame, "parentFrame", None)
    if parent is None:  # pinocchio < 3.2
        parent = frame.previousFrame
    return bool(model.frames[parent].type == pin.FrameType.JOINT)


def _fixed_link_inertia(model: pin.Model, frame: pin.Frame) -> pin.Inertia:
    """A fixed link's inertia in its body's joint frame (Pinocchio stores it on the frame of
    its fixed joint, or on the body frame)."""
    total = frame.placement.act(frame.inertia)
    parent = getattr(frame, "parentFrame", None)
    if parent is None:  # pinocchio < 3.2
        parent = frame.previousFrame
    if parent < len(model.frames):
        prev = model.frames[parent]
        if prev.type == pin.FrameType.FIXED_JOINT:
            total = total + prev.placement.act(prev.inertia)
    return total
