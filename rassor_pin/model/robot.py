"""The one robot type: any fixed-base URDF in Pinocchio, with its payload links.

Above the model layer a robot has one real coordinate per joint, q ∈ ℝᴺ (N = Pinocchio's
``nv``, its joint order): a revolute or ``continuous`` joint's angle [rad] (never wrapped), a
prismatic joint's displacement [m]. :meth:`RobotModel.config` builds Pinocchio's configuration
of it ((cos, sin) for a ``continuous`` joint) with q = q_urdf + q_offset. Payload links are
fixed links whose mass changes or is unknown (regolith in a drum, a tool at a flange), each
carried by one moving body; setting a mass keeps the centre of mass and scales the inertia.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import NonPhysicalParameterError, PayloadLinkError, UrdfError
from ..params import JOINT_UNITS
from .gravity import check_gravity
from .inertia import inertia_from_parameters, parameters_from_inertia, transform_parameters

if TYPE_CHECKING:
    from .paper_view import PaperView

MAX_LINK_MASS_KG = 1e5
"""Largest accepted link or payload mass [kg]: ten times a large excavator's boom."""


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint: URDF ``name`` and ``type``, Pinocchio's joint id ``index`` (1 … N),
    ``idx_q`` (into Pinocchio's configuration; 2 entries for ``continuous``), ``idx_v`` (into q̇
    and this library's q) and ``child_link`` (the link it moves: the body's name)."""

    name: str
    type: str
    index: int
    idx_q: int
    idx_v: int
    child_link: str

    @property
    def unit(self) -> str:
        return JOINT_UNITS[self.type]  # "rad" or "m"


@dataclass(frozen=True, eq=False)
class PayloadLink:
    """A fixed link whose mass changes or is estimated: ``name``, the joint id ``body`` of the
    body carrying it, its frame in that joint's frame (``placement``), its 10 parameters in its
    own frame (``nominal``) and per kilogram (``shape``, default from ``nominal``; kept at mass
    0 so a later mass restores the same body; a point at the origin for a massless link)."""

    name: str
    body: int
    placement: pin.SE3
    nominal: np.ndarray
    shape: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if self.shape.size == 0:
            m = float(self.nominal[0])
            object.__setattr__(self, "shape", self.nominal / m if m > 0 else np.eye(10)[0])

    @property
    def mass(self) -> float:
        """Current mass [kg]."""
        return float(self.nominal[0])

    def per_kg(self) -> np.ndarray:
        """Parameters per kilogram in the body's joint frame."""
        return transform_parameters(self.placement, self.shape)

    def body_parameters(self, mass: float) -> np.ndarray:
        """The link's parameters at ``mass`` kg, in the body's joint frame."""
        return mass * self.per_kg()


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A validated fixed-base robot (module doc): Pinocchio's ``model`` (gravity (0, 0, −g)),
    ``visual_model`` and ``collision_model`` (``None`` without geometry), ``urdf_path`` (``None``
    for a string), ``urdf_text``, ``gravity`` g [m/s²], ``q_offset`` (N,), the actuated
    ``joints`` in Pinocchio's order, the ``payloads``, the ``ignored`` URDF elements (no
    dynamics; ``"tag name"``), ``notes`` on what loading did (geometry skipped, …) and the
    ``fixed_joints`` it held fixed (load_model's argument, for a reload)."""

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
    fixed_joints: tuple[str, ...] = ()

    @property
    def nv(self) -> int:
        return int(self.model.nv)  # N

    @property
    def name(self) -> str:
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
        return tuple(j.child_link for j in self.joints)  # the names of the bodies

    @property
    def payload_links(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.payloads)

    @property
    def has_continuous(self) -> bool:
        return "continuous" in self.joint_types

    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.gravity])  # [m/s²]

    @property
    def effort_limit(self) -> np.ndarray:
        return np.array(self.model.effortLimit, dtype=float)  # (N,) [N·m or N]

    @property
    def velocity_limit(self) -> np.ndarray:
        return np.array(self.model.velocityLimit, dtype=float)  # (N,) [rad/s or m/s]

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) per joint [rad or m]; ±inf for ``continuous`` joints."""
        lo, hi = np.full(self.nv, -math.inf), np.full(self.nv, math.inf)
        for j in self.joints:
            if j.type != "continuous":
                lo[j.idx_v] = float(self.model.lowerPositionLimit[j.idx_q])
                hi[j.idx_v] = float(self.model.upperPositionLimit[j.idx_q])
        return lo + self.q_offset, hi + self.q_offset

    @functools.cached_property
    def _config_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(idx_q of the other joints, their idx_v, (idx_q, idx_v) of the continuous ones)."""
        m = self.config_map.astype(np.intp)
        plain, cont = m[m[:, 2] == 0], m[m[:, 2] == 1]
        return plain[:, 0], plain[:, 1], cont[:, :2]

    @property
    def config_map(self) -> np.ndarray:
        """Per joint (idx_q, idx_v, continuous flag), shape (N, 3), for compiled kernels."""
        rows = [(j.idx_q, j.idx_v, int(j.type == "continuous")) for j in self.joints]
        return np.array(rows, dtype=np.int64)

    def config(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio's configuration (nq,) of joint coordinates q (N,) [rad or m]."""
        out = np.empty(self.model.nq) if out is None else out
        self.configs(q, out.reshape(1, -1))
        return out

    def configs(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """:meth:`config` of many rows, (n, N) → (n, nq)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.nv)
        out = np.empty((q.shape[0], self.model.nq)) if out is None else out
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
        return self.q_offset.copy()  # q of Pinocchio's neutral configuration

    @property
    def pi(self) -> np.ndarray:
        """Pinocchio's 10 standard parameters of every body, shape (10 N,)."""
        return np.concatenate([parameters_from_inertia(i) for i in list(self.model.inertias)[1:]])

    def payload(self, link: str) -> PayloadLink:
        """The payload link called ``link``; PayloadLinkError (listing them) if none."""
        if (found := next((p for p in self.payloads if p.name == link), None)) is not None:
            return found
        msg = (
            f"{link!r} is not a payload link of this robot (payload links: "
            f"{list(self.payload_links) or 'none'}); name it with --payload-link / "
            "[robot] payload_links"
        )
        raise PayloadLinkError(msg, self.urdf_path, link)

    def payload_masses(self) -> dict[str, float]:
        return {p.name: p.mass for p in self.payloads}  # [kg]

    def empty_parameters(self) -> np.ndarray:
        """π with every payload link's mass set to 0, shape (10 N,)."""
        pi = self.pi
        for p in self.payloads:
            pi[10 * (p.body - 1) : 10 * p.body] -= p.body_parameters(p.mass)
        return pi

    def with_payload_masses(self, masses: Mapping[str, float]) -> RobotModel:
        """The same robot with the named payload links' masses set [kg] (centres of mass kept,
        inertias scaled); NonPhysicalParameterError for a negative or non-finite mass,
        PayloadLinkError for an unknown link."""
        model = self.model.copy()
        payloads = list(self.payloads)
        for link, m in masses.items():
            finite = not isinstance(m, bool) and isinstance(m, int | float) and math.isfinite(m)
            if not finite or not 0 <= m <= MAX_LINK_MASS_KG:
                want = f">= 0 and at most {MAX_LINK_MASS_KG:g}" if finite else "a finite number"
                msg = f"payload mass of {link!r} = {m!r} kg must be {want}"
                raise NonPhysicalParameterError(msg, link, m)
            p = self.payload(link)
            body = model.inertias[p.body].toDynamicParameters()
            body = body - p.body_parameters(p.mass) + p.body_parameters(float(m))
            model.inertias[p.body] = inertia_from_parameters(body)
            new = PayloadLink(p.name, p.body, p.placement, float(m) * p.shape, p.shape)
            payloads[payloads.index(p)] = new
        return dataclasses.replace(self, model=model, payloads=tuple(payloads))

    def with_gravity(self, gravity: float) -> RobotModel:
        """The same robot under another gravity magnitude [m/s²]."""
        check_gravity(gravity)
        model = self.model.copy()
        model.gravity = pin.Motion(np.array([0.0, 0.0, -float(gravity)]), np.zeros(3))
        return dataclasses.replace(self, model=model, gravity=float(gravity))

    @functools.cached_property
    def _paper(self) -> tuple[PaperView | None, UrdfError | None]:
        from .paper_view import paper_view

        try:
            return paper_view(self), None
        except UrdfError as exc:
            return None, exc

    @property
    def paper(self) -> PaperView | None:
        """The paper's θ view (:mod:`.paper_view`), or ``None`` for another structure."""
        return self._paper[0]

    def require_paper(self) -> PaperView:
        """:attr:`paper`, or the structure error that says why the robot does not fit it."""
        view, exc = self._paper
        if exc is not None:
            raise exc
        assert view is not None
        return view


def payload_links_from(
    model: pin.Model, links: Sequence[str], path: Path | None
) -> tuple[PayloadLink, ...]:
    """The payload links, each fixed (maybe through fixed joints) to a moving body;
    PayloadLinkError for an unknown link, one fixed to the world or one that moves."""
    out = []
    for link in links:
        if not model.existFrame(link, pin.FrameType.BODY):
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            msg = f"there is no link named {link!r} to hold a payload; links: {bodies}"
            raise PayloadLinkError(msg, path, link)
        frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        if frame.parentJoint == 0:
            msg = (
                f"payload link {link!r} is fixed to the world: its mass never acts on a joint; "
                "name a link carried by a moving joint"
            )
            raise PayloadLinkError(msg, path, link)
        parent = model.frames[frame.parentFrame]
        if link in list(model.names)[1:] or parent.type == pin.FrameType.JOINT:
            msg = (
                f"payload link {link!r} is the child of a moving joint; a payload is a fixed "
                "link (fix it to the drum, bucket or flange with a fixed joint)"
            )
            raise PayloadLinkError(msg, path, link)
        inertia = parameters_from_inertia(fixed_link_inertia(model, link))
        nominal = transform_parameters(frame.placement.inverse(), inertia)
        out.append(PayloadLink(link, int(frame.parentJoint), frame.placement, nominal))
    return tuple(out)


def fixed_link_inertia(model: pin.Model, link: str) -> pin.Inertia:
    """A fixed link's inertia in its body's joint frame (Pinocchio splits it between the link's
    body frame and its fixed joint's frame)."""
    frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
    parent = model.frames[frame.parentFrame]
    inertia = frame.placement.act(frame.inertia)
    if parent.type == pin.FrameType.FIXED_JOINT:
        inertia = inertia + parent.placement.act(parent.inertia)
    return inertia
