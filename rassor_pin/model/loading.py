"""A RASSOR-like URDF in Pinocchio: loading, validation, known constants and the true θ.

The paper's model (eqs 1–6) holds for any two-link chain of parallel revolute joints whose
plane of motion is vertical, provided that (paper Fig. 1 conventions):

* the arm is horizontal at q1 = 0 and a positive q1 lifts it,
* the arm's centre of mass and the drum's centre of mass (at q2 = 0) lie on the arm's line,
  the drum's pointing away from the arm's pivot.

Any URDF that satisfies these, with real link inertias and any fixed child links, maps
exactly onto θ; :func:`load_model` checks every condition and refuses clearly otherwise.
A URDF whose zero angles differ from the paper's (e.g. example-robot-data's double pendulum,
which hangs along z at q = 0) is used with ``q_offset``: q_paper = q_urdf + q_offset [rad].

The map from Pinocchio's 20 dynamic parameters π (10 per body, about the joint frame) to the
rigid part of θ is read off Pinocchio's own joint-torque regressor (``K``), see
:func:`rigid_parameter_map`.
"""

from __future__ import annotations

import importlib.metadata
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import (
    AxisError,
    GravityPlaneError,
    JointStructureError,
    NonPhysicalParameterError,
    OffAxisMassError,
    UrdfError,
    UrdfParseError,
)
from ..params import THETA_NAMES, KnownConstants
from .validation import (
    check_model_matches_file,
    check_xml_structure,
    has_link,
    parse_xml,
    read_urdf_file,
)

LUNAR_GRAVITY = 1.65
"""Magnitude of lunar surface gravity used in the paper's Table 1 [m/s²]."""
MARS_GRAVITY = 3.721
"""Magnitude of Martian surface gravity [m/s²]."""
EARTH_GRAVITY = 9.80665
"""Standard gravity [m/s²]."""

DEFAULT_URDF = "rassor.urdf"
REGOLITH_LINK = "regolith"

MIN_GRAVITY = 1e-6
"""Smallest accepted gravity magnitude [m/s²] (the asteroid Bennu has about 6e-5)."""
MAX_GRAVITY = 100.0
"""Largest accepted gravity magnitude [m/s²] (Jupiter's cloud tops have 24.8)."""

TOL_AXIS = 1e-4
"""Tolerance on axis parallelism and on gravity lying in the plane (|cos|, dimensionless);
``rpy="1.5708 0 0"`` (π/2 rounded) leaves 3.7e-6, well inside."""
TOL_ANGLE = 1e-4
"""Largest accepted angle of a centre of mass off the arm's line, or of the arm off horizontal
at q = 0 [rad]; beyond it the sin terms that θ cannot express are refused."""
TOL_STRUCTURE = 1e-4
"""Largest accepted relative residual |τ_Pinocchio − Y θ| / |τ| on random states: a backstop
behind the geometric checks, of the order of TOL_ANGLE (centres of mass within TOL_ANGLE of
the arm's line leave residuals of that relative size)."""


# --- locating files ------------------------------------------------------------------------


def urdf_dir() -> Path:
    """The folder of the URDFs shipped with rassor-pin.

    In a source checkout this is the top-level ``urdf/`` folder; in an installed package
    it is ``<prefix>/share/rassor-pin/urdf``.
    """
    candidates = [
        Path(__file__).resolve().parents[2] / "urdf",
        Path(sys.prefix) / "share" / "rassor-pin" / "urdf",
    ]
    for candidate in candidates:
        if (candidate / DEFAULT_URDF).is_file():
            return candidate
    raise UrdfParseError(
        "the shipped URDFs were not found (looked in "
        + ", ".join(str(c) for c in candidates)
        + "); reinstall rassor-pin with `pip install .`"
    )


def urdf_path(name: str = DEFAULT_URDF) -> Path:
    """Path of a shipped URDF, e.g. ``urdf_path("rassor_drum.urdf")``."""
    return urdf_dir() / name


def example_robot_data_dir() -> Path:
    """The ``share`` folder of the example-robot-data package (robots/ lives below it).

    The example-robot-data wheel ships the robot files but no Python loader module; its
    files are found through the installed distribution's file list.
    """
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError as exc:
        raise UrdfParseError(
            "example-robot-data is not installed; `pip install example-robot-data`"
        ) from exc
    for f in files:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and "robots" in parts:
            full = Path(str(f.locate()))
            i = full.parts.index("example-robot-data")
            return Path(*full.parts[:i])
    raise UrdfParseError("example-robot-data is installed but ships no robots/ folder")


def example_robot_urdf(relative: str) -> Path:
    """Path of a URDF of example-robot-data, e.g.
    ``"double_pendulum_description/urdf/double_pendulum.urdf"``."""
    path = example_robot_data_dir() / "example-robot-data" / "robots" / relative
    if not path.is_file():
        raise UrdfParseError(f"no such example-robot-data file: {path}")
    return path


# --- results --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A validated two-joint excavator model in Pinocchio, with the paper's θ.

    Attributes:
        model: Pinocchio model, gravity set to (0, 0, −g) [m/s²].
        visual_model: Visual geometry (``None`` if loaded without geometry).
        collision_model: Collision geometry (``None`` if loaded without geometry).
        urdf_path: The URDF file (``None`` if loaded from a string).
        urdf_text: The URDF's XML text as loaded.
        gravity: Magnitude g [m/s²].
        q_offset: q_paper = q_urdf + q_offset [rad], shape (2,).
        joint_names: (arm joint, drum joint).
        link_names: (arm link, drum link): the child links of the two joints.
        regolith_link: Name of the regolith link, or ``None`` if the URDF has none.
        constants: The known constants.
        m_reg: The URDF's regolith mass [kg] (0 if there is no regolith link).
        pi: Pinocchio's dynamic parameters of both bodies, shape (20,).
        K: Map from π to the rigid part of θ (p1, p2, p3, G1, G2), shape (5, 20).
        B: Parameters of canonical bodies, shape (20, 5): columns 0–2 give (p1, p2, p3) from
            the inertial part of Pinocchio's regressor, columns 3–4 give (G1, G2) from its
            gravity part, see :mod:`rassor_pin.dynamics.regressor`. K[:3] B[:, :3] = I and
            K[3:] B[:, 3:] = I.
        theta: The URDF's true θ, shape (9,).
        effort_limit: Joint torque limits from ``<limit effort>`` [N·m], shape (2,).
        velocity_limit: Joint speed limits from ``<limit velocity>`` [rad/s], shape (2,).
        position_limits: (lower, upper) in the paper's q convention [rad], each shape (2,).
        structure_residual: max relative |τ_Pinocchio − Y θ| / |τ| over random states.
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    collision_model: pin.GeometryModel | None
    urdf_path: Path | None
    urdf_text: str
    gravity: float
    q_offset: np.ndarray
    joint_names: tuple[str, str]
    link_names: tuple[str, str]
    regolith_link: str | None
    constants: KnownConstants
    m_reg: float
    pi: np.ndarray
    K: np.ndarray
    B: np.ndarray
    theta: np.ndarray
    effort_limit: np.ndarray
    velocity_limit: np.ndarray
    position_limits: tuple[np.ndarray, np.ndarray]
    structure_residual: float
    regolith_inertia: pin.Inertia | None = field(default=None, repr=False)

    @property
    def m2(self) -> float:
        """Drum + regolith mass [kg]."""
        return float(self.model.inertias[2].mass)

    @property
    def name(self) -> str:
        """The URDF file's name, or ``"<string>"``."""
        return self.urdf_path.name if self.urdf_path is not None else "<string>"

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio ``Data`` for :attr:`model`."""
        return self.model.createData()

    def to_pinocchio(self, q: np.ndarray) -> np.ndarray:
        """Paper joint angles [rad] to the URDF's joint angles [rad]."""
        return np.asarray(q, dtype=float) - self.q_offset

    def theta_dict(self) -> dict[str, float]:
        """θ keyed by name."""
        return {n: float(v) for n, v in zip(THETA_NAMES, self.theta, strict=True)}

    def with_regolith_mass(self, mass: float) -> RobotModel:
        """The same robot with another regolith mass [kg].

        The regolith link keeps its centre of mass and its inertia scales with its mass, so in
        the shipped point-mass URDF a2 is kept and m2 = m_ex + m_reg.

        Raises:
            NonPhysicalParameterError: ``mass`` negative or not finite.
            UrdfError: the URDF has no regolith link.
        """
        if not np.isfinite(mass) or mass < 0:
            raise NonPhysicalParameterError(
                f"regolith mass = {mass!r} kg must be finite and >= 0", "regolith_mass", mass
            )
        if self.regolith_link is None or self.regolith_inertia is None:
            raise UrdfError(
                f"there is no link named {REGOLITH_LINK!r} (fixed to the drum) whose mass could "
                "be set; add one, or change the drum link's mass in the URDF",
                self.urdf_path,
            )
        old = self.regolith_inertia
        if old.mass > 0:
            scale = mass / old.mass
            new = pin.Inertia(mass, old.lever.copy(), old.inertia * scale)
        else:
            new = pin.Inertia(mass, old.lever.copy(), np.zeros((3, 3)))
        model = self.model.copy()
        empty = pin.Inertia.FromDynamicParameters(
            model.inertias[2].toDynamicParameters() - old.toDynamicParameters()
        )
        model.inertias[2] = pin.Inertia.FromDynamicParameters(
            empty.toDynamicParameters() + new.toDynamicParameters()
        )
        return self._rebuilt(model, self.gravity, new)

    def with_gravity(self, gravity: float) -> RobotModel:
        """The same robot under another gravity magnitude [m/s²]."""
        _check_gravity(gravity)
        return self._rebuilt(self.model.copy(), gravity, self.regolith_inertia)

    def _rebuilt(
        self, model: pin.Model, gravity: float, regolith_inertia: pin.Inertia | None
    ) -> RobotModel:
        """Validate a modified copy of this robot's Pinocchio model and recompute θ."""
        return _finish(
            model,
            visual=self.visual_model,
            collision=self.collision_model,
            path=self.urdf_path,
            text=self.urdf_text,
            gravity=gravity,
            q_offset=self.q_offset,
            regolith_link=self.regolith_link,
            regolith_inertia=regolith_inertia,
            tol_angle=TOL_ANGLE,
        )


# --- loading --------------------------------------------------------------------------------


def load_model(
    urdf: str | Path | None = None,
    gravity: float = LUNAR_GRAVITY,
    *,
    q_offset: Sequence[float] = (0.0, 0.0),
    urdf_string: str | None = None,
    regolith_link: str = REGOLITH_LINK,
    with_geometry: bool = True,
    package_dirs: Sequence[str | Path] = (),
    tol_angle: float = TOL_ANGLE,
) -> RobotModel:
    """Load and validate a URDF of a lifting arm + bucket drum.

    Args:
        urdf: URDF file; the shipped ``urdf/rassor.urdf`` if ``None`` and no ``urdf_string``.
        gravity: Magnitude g of gravity along the world's −z [m/s²] (default lunar, 1.65).
        q_offset: q_paper = q_urdf + q_offset [rad], for URDFs whose zero angles differ from
            the paper's (the arm horizontal at q1 = 0, drum's centre of mass on the arm's
            line at q2 = 0).
        urdf_string: URDF XML text instead of a file.
        regolith_link: Name of the link (fixed to the drum) that holds the regolith.
        with_geometry: Also load visual and collision geometry (for meshcat).
        package_dirs: Folders in which ``package://`` mesh paths are resolved
            (example-robot-data's folder is always added).
        tol_angle: Largest accepted angle of a centre of mass off the arm's line [rad].

    Returns:
        The validated model with its known constants and true θ.

    Raises:
        UrdfParseError: missing, unreadable or malformed (e.g. truncated) file.
        JointStructureError: not exactly two revolute joints in one chain, or a
            ``continuous``/prismatic joint.
        MissingInertiaError: a moving link without ``<inertial>``.
        AxisError: joint axes not parallel, or a positive q1 that lowers the arm.
        GravityPlaneError: gravity not in the plane of motion, or arm not horizontal at q = 0.
        OffAxisMassError: a centre of mass off the arm's line.
        NonPhysicalParameterError: g <= 0, negative mass, non-physical inertia.
    """
    _check_gravity(gravity)
    path, text = _read_source(urdf, urdf_string)
    root = parse_xml(text, path)
    check_xml_structure(root, path)
    model, model_said = _build_model(text, path)
    check_model_matches_file(model, root, path, model_said)
    visual, collision = (
        _load_geometry(model, text, path, package_dirs) if with_geometry else (None, None)
    )
    reg_name = regolith_link if has_link(root, regolith_link) else None
    reg_inertia = _fixed_link_inertia(model, reg_name) if reg_name is not None else None
    return _finish(
        model,
        visual=visual,
        collision=collision,
        path=path,
        text=text,
        gravity=gravity,
        q_offset=np.asarray(q_offset, dtype=float).reshape(2),
        regolith_link=reg_name,
        regolith_inertia=reg_inertia,
        tol_angle=tol_angle,
    )


def _build_model(text: str, path: Path | None) -> tuple[pin.Model, str]:
    """Pinocchio's model of the URDF text, and what its parser (urdfdom) printed on stderr:
    it prints its complaints there and carries on, or fails with a generic message."""
    model, said, exc = _capture_stderr(lambda: pin.buildModelFromXML(text))
    if exc is not None or model is None:
        lines = [ln.strip() for ln in said.splitlines() if ln.strip() and " at line " not in ln]
        detail = f" (the parser said: {'; '.join(lines[:4])})" if lines else ""
        raise UrdfParseError(
            f"Pinocchio could not build a model from it: {exc}{detail}; write every number "
            'plainly (no spaces inside the quotes, no XML entities, e.g. effort="80")',
            path,
        ) from exc
    return model, said


def _capture_stderr(
    build: Callable[[], pin.Model],
) -> tuple[pin.Model | None, str, Exception | None]:
    """Run ``build`` with the process's stderr (file descriptor 2) captured; returns its
    result (or ``None``), what was printed and the exception raised (or ``None``)."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no usable stderr: run as it is
        saved = -1
    model = None
    error: Exception | None = None
    with tempfile.TemporaryFile() as tmp:
        if saved >= 0:
            os.dup2(tmp.fileno(), 2)
        try:
            model = build()
        except Exception as exc:  # pinocchio raises bare RuntimeError/ValueError
            error = exc
        finally:
            if saved >= 0:
                os.dup2(saved, 2)
                os.close(saved)
        tmp.seek(0)
        said = tmp.read().decode("utf-8", "replace")
    return model, said, error


def _read_source(urdf: str | Path | None, urdf_string: str | None) -> tuple[Path | None, str]:
    """The URDF's path (``None`` for text) and its XML text."""
    if urdf_string is not None:
        return None, urdf_string
    path = Path(urdf) if urdf is not None else urdf_path()
    text = read_urdf_file(path, "give the path of a .urdf file (or omit it for the shipped model)")
    return path, text


def _load_geometry(
    model: pin.Model, text: str, path: Path | None, package_dirs: Sequence[str | Path]
) -> tuple[pin.GeometryModel, pin.GeometryModel]:
    """Visual and collision geometry; ``package://`` resolved in ``package_dirs``, the
    URDF's folder and example-robot-data's."""
    dirs = [str(d) for d in package_dirs]
    if path is not None:
        dirs.append(str(path.parent))
    try:
        dirs.append(str(example_robot_data_dir()))
    except UrdfParseError:
        pass
    try:
        visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, None, dirs)
        collision = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.COLLISION, None, dirs)
    except Exception as exc:
        raise UrdfParseError(
            f"its visual/collision geometry could not be loaded ({exc}); fix the mesh "
            "paths, pass package_dirs=..., or load with with_geometry=False",
            path,
        ) from exc
    return visual, collision


def _check_gravity(gravity: float) -> None:
    """A finite g within [MIN_GRAVITY, MAX_GRAVITY]."""
    if (
        isinstance(gravity, bool)
        or not isinstance(gravity, int | float)
        or not math.isfinite(gravity)
        or gravity <= 0
    ):
        raise NonPhysicalParameterError(
            f"gravity = {_plain(gravity)} m/s² must be a positive number (lunar 1.65, Mars "
            "3.721, Earth 9.81)",
            "gravity",
            gravity,
        )
    if not MIN_GRAVITY <= gravity <= MAX_GRAVITY:
        raise NonPhysicalParameterError(
            f"gravity = {gravity:g} m/s² is outside the plausible range [{MIN_GRAVITY:g}, "
            f"{MAX_GRAVITY:g}] m/s² (lunar 1.65, Mars 3.721, Earth 9.81); give the magnitude "
            "in m/s²",
            "gravity",
            gravity,
        )


def _plain(x: object) -> str:
    """A number as plain text (no numpy repr)."""
    return repr(float(x)) if isinstance(x, int | float | np.floating) else repr(x)


def _fixed_link_inertia(model: pin.Model, link: str) -> pin.Inertia | None:
    """Inertia of a link merged into its parent body, in the parent joint's frame."""
    if not model.existFrame(link):
        return None
    frame = model.frames[model.getFrameId(link)]
    if frame.parentJoint != 2:
        return None
    # Pinocchio stores a merged link's inertia on the frame of its fixed joint (or the body's).
    total = frame.placement.act(frame.inertia)
    parent = getattr(frame, "parentFrame", None)
    if parent is None:  # pinocchio < 3.2
        parent = frame.previousFrame
    if parent < len(model.frames):
        prev = model.frames[parent]
        if prev.type == pin.FrameType.FIXED_JOINT:
            total = total + prev.placement.act(prev.inertia)
    return total


# --- validation and θ -----------------------------------------------------------------------


def _joint_axes_world(model: pin.Model, data: pin.Data, q: np.ndarray) -> list[np.ndarray]:
    pin.computeJointJacobians(model, data, q)
    axes = []
    for j in (1, 2):
        J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.WORLD)
        w = np.array(J[3:, j - 1], dtype=float)
        axes.append(w / np.linalg.norm(w))
    return axes


def rigid_parameter_map(model: pin.Model, q_offset: np.ndarray) -> np.ndarray:
    """The 5×20 map K from Pinocchio's π to (p1, p2, p3, G1, G2), read off its regressor.

    With Y_π(q, v, a) Pinocchio's joint-torque regressor (τ = Y_π π) in paper angles:

    * p2 = M22 → row 2 of Y_π(0, 0, e2) − Y_π(0, 0, 0);
    * p1 ± 2 p3 = M11 at q2 = 0 and q2 = π → row 1 of Y_π(q, 0, e1) − Y_π(q, 0, 0);
    * G2 = G_2(0), G1 = G_1(0) − G_2(0) → Y_π(0, 0, 0) (eq. 4 at q = 0).

    Args:
        model: Pinocchio model with gravity set.
        q_offset: q_paper = q_urdf + q_offset [rad].

    Returns:
        K, shape (5, 20).
    """
    data = model.createData()
    z = np.zeros(2)

    def Y(q_paper: np.ndarray, a: np.ndarray) -> np.ndarray:
        return np.array(pin.computeJointTorqueRegressor(model, data, q_paper - q_offset, z, a))

    e1, e2 = np.eye(2)
    q0 = np.zeros(2)
    qpi = np.array([0.0, np.pi])
    G0 = Y(q0, z)
    M11_0 = (Y(q0, e1) - G0)[0]
    Gpi = Y(qpi, z)
    M11_pi = (Y(qpi, e1) - Gpi)[0]
    p2 = (Y(q0, e2) - G0)[1]
    p1 = 0.5 * (M11_0 + M11_pi)
    p3 = 0.25 * (M11_0 - M11_pi)
    return np.vstack([p1, p2, p3, G0[0] - G0[1], G0[1]])


def _dyn(inertia: pin.Inertia) -> np.ndarray:
    return np.array(inertia.toDynamicParameters(), dtype=float)


def _first_moment_params(direction: np.ndarray) -> np.ndarray:
    """Dynamic parameters [m, mc, I] of a pure first moment (m = 0, mc = direction, I = 0)."""
    params = np.zeros(10)
    params[1:4] = direction
    return params


@dataclass(frozen=True)
class _ArmFrame:
    """The paper's plane of motion at its q = 0, in the world frame.

    Attributes:
        u1, u2: Unit joint axes.
        p1, p2: Joint origins [m].
        a1: Arm length, distance between the axes [m].
        x_hat: Unit vector along the arm's line (pivot to drum axis).
        y_hat: In-plane unit vector perpendicular to the arm (vertical at q = 0).
        R1, R2: Rotations of the joint frames.
    """

    u1: np.ndarray
    u2: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    a1: float
    x_hat: np.ndarray
    y_hat: np.ndarray
    R1: np.ndarray
    R2: np.ndarray


def _finish(
    model: pin.Model,
    *,
    visual: pin.GeometryModel | None,
    collision: pin.GeometryModel | None,
    path: Path | None,
    text: str,
    gravity: float,
    q_offset: np.ndarray,
    regolith_link: str | None,
    regolith_inertia: pin.Inertia | None,
    tol_angle: float,
) -> RobotModel:
    """Validate the Pinocchio model against the paper's structure and compute θ."""
    model.gravity = pin.Motion(np.array([0.0, 0.0, -gravity]), np.zeros(3))
    names = _check_chain(model, path)
    link_names = _child_link_names(model)
    _check_body_inertias(model, link_names)
    data = model.createData()
    frame = _arm_frame(model, data, q_offset, names, path, tol_angle)
    h1, h2 = _check_masses_on_line(model, data, frame, names, link_names, q_offset, path, tol_angle)
    pi = np.concatenate([_dyn(model.inertias[1]), _dyn(model.inertias[2])])
    K = rigid_parameter_map(model, q_offset)
    B = _canonical_basis(K, frame)
    theta = np.concatenate([K @ pi, np.array(model.damping), np.array(model.friction)])
    residual = _structure_residual(model, pi, B, K, q_offset)
    if residual > TOL_STRUCTURE:
        raise OffAxisMassError(
            f"Pinocchio's dynamics differ from the paper's structure by {residual:.3g} "
            "(relative torque residual on random states); check the centres of mass and "
            "joint placements",
            path,
            link_names[1],
            float("nan"),
            float("nan"),
        )
    constants, m_reg = _known_constants(model, frame, h1, h2, gravity, regolith_inertia)
    lower = np.array(model.lowerPositionLimit, dtype=float) + q_offset
    upper = np.array(model.upperPositionLimit, dtype=float) + q_offset
    return RobotModel(
        model=model,
        visual_model=visual,
        collision_model=collision,
        urdf_path=path,
        urdf_text=text,
        gravity=float(gravity),
        q_offset=q_offset.copy(),
        joint_names=names,
        link_names=link_names,
        regolith_link=regolith_link,
        constants=constants,
        m_reg=m_reg,
        pi=pi,
        K=K,
        B=B,
        theta=theta,
        effort_limit=np.array(model.effortLimit, dtype=float),
        velocity_limit=np.array(model.velocityLimit, dtype=float),
        position_limits=(lower, upper),
        structure_residual=residual,
        regolith_inertia=regolith_inertia,
    )


def _check_chain(model: pin.Model, path: Path | None) -> tuple[str, str]:
    """The two joints' names; refuses anything but two revolute joints in one chain."""
    names = (model.names[1], model.names[2])
    if model.njoints != 3 or model.nq != 2 or model.nv != 2:
        raise JointStructureError(
            f"the model has {model.njoints - 1} joints with nq = {model.nq}; need exactly two "
            "revolute joints",
            path,
            tuple(model.names[1:]),
        )
    if model.parents[2] != 1:
        raise JointStructureError(
            f"joints {names[0]!r} and {names[1]!r} are not in one chain (the drum joint must "
            "be below the arm joint); attach the drum joint's parent link to the arm",
            path,
            names,
        )
    return names


def _check_body_inertias(model: pin.Model, link_names: tuple[str, str]) -> None:
    """Masses >= 0 (the drum's > 0) and rotational inertias positive semi-definite."""
    for j, link in zip((1, 2), link_names, strict=True):
        inertia = model.inertias[j]
        if not np.isfinite(inertia.mass) or inertia.mass < 0:
            raise NonPhysicalParameterError(
                f"link {link!r}: mass {inertia.mass} kg must be >= 0", f"{link}.mass", inertia.mass
            )
        eig = np.linalg.eigvalsh(inertia.inertia)
        if eig.min() < -1e-12 * max(1.0, eig.max()):
            raise NonPhysicalParameterError(
                f"link {link!r}: rotational inertia about its centre of mass has eigenvalue "
                f"{eig.min():.3g} kg·m² < 0; fix ixx..izz",
                f"{link}.inertia",
                eig.tolist(),
            )
    if model.inertias[2].mass <= 0:
        raise NonPhysicalParameterError(
            f"the drum body {link_names[1]!r} has no mass; the paper's m2 must be > 0",
            f"{link_names[1]}.mass",
            model.inertias[2].mass,
        )


def _arm_frame(
    model: pin.Model,
    data: pin.Data,
    q_offset: np.ndarray,
    names: tuple[str, str],
    path: Path | None,
    tol_angle: float,
) -> _ArmFrame:
    """The plane of motion at the paper's q = 0; refuses axes that are not parallel and
    horizontal, and an arm that is not horizontal-and-lifted-by-positive-q1."""
    q0 = -q_offset  # the paper's q = 0 in URDF angles
    u1, u2 = _joint_axes_world(model, data, q0)
    _check_axes(u1, u2, names, path)
    pin.forwardKinematics(model, data, q0)
    p1w = np.array(data.oMi[1].translation)
    p2w = np.array(data.oMi[2].translation)
    arm = p2w - p1w
    arm -= (arm @ u1) * u1
    a1 = float(np.linalg.norm(arm))
    if a1 < 1e-9:
        raise JointStructureError(
            f"joint {names[1]!r}'s axis coincides with joint {names[0]!r}'s (arm length {a1} m); "
            "the drum joint must sit at the arm's end",
            path,
            names,
        )
    x_hat = arm / a1
    _check_arm_direction(u1, x_hat, q_offset, names[0], path, tol_angle)
    return _ArmFrame(
        u1=u1,
        u2=u2,
        p1=p1w,
        p2=p2w,
        a1=a1,
        x_hat=x_hat,
        y_hat=np.cross(u1, x_hat),
        R1=np.array(data.oMi[1].rotation),
        R2=np.array(data.oMi[2].rotation),
    )


def _check_axes(u1: np.ndarray, u2: np.ndarray, names: tuple[str, str], path: Path | None) -> None:
    """Joint 1's axis horizontal (gravity in the plane); joint 2's parallel to it."""
    if abs(u1[2]) > TOL_AXIS:
        raise GravityPlaneError(
            f"joint {names[0]!r}: its axis {np.round(u1, 6).tolist()} (world frame) is not "
            f"horizontal (cos to the vertical {u1[2]:.3g}), so gravity (−z) is not in the plane "
            "of motion; rotate the joint so its axis is horizontal",
            path,
            names[0],
            float(u1[2]),
        )
    if np.linalg.norm(np.cross(u1, u2)) > TOL_AXIS or float(u1 @ u2) < 0:
        raise AxisError(
            f"joint {names[1]!r}: axis {np.round(u2, 6).tolist()} is not parallel to, and in the "
            f"same direction as, joint {names[0]!r}'s axis {np.round(u1, 6).tolist()} (world "
            "frame); give both joints the same axis",
            path,
            names[1],
            u2,
        )


def _check_arm_direction(
    u1: np.ndarray,
    x_hat: np.ndarray,
    q_offset: np.ndarray,
    joint: str,
    path: Path | None,
    tol_angle: float,
) -> None:
    """The paper's arm direction at q1 = 0: horizontal, and lifted by a positive q1."""
    target = np.cross(np.array([0.0, 0.0, 1.0]), u1)
    target /= np.linalg.norm(target)
    delta = math.atan2(float(np.cross(u1, x_hat) @ target), float(x_hat @ target))
    if abs(abs(delta) - math.pi) <= tol_angle:
        raise AxisError(
            f"joint {joint!r}: a positive angle lowers the arm (axis "
            f"{np.round(u1, 6).tolist()}), so G1 and G2 would be negative; reverse both joint "
            "axes (e.g. 0 1 0 -> 0 -1 0)",
            path,
            joint,
            u1,
        )
    if abs(delta) > tol_angle:
        raise GravityPlaneError(
            f"joint {joint!r}: at the paper's q1 = 0 the arm is {math.degrees(delta):.4g}° "
            "away from horizontal-and-lifting-with-positive-q1; the paper needs it horizontal "
            "(G = G1 cos q1 + ...). Rotate the joint's origin, or load with q_offset = "
            f"({q_offset[0] - delta:.6f}, {q_offset[1]:.6f}) rad",
            path,
            joint,
            delta,
        )


def _check_masses_on_line(
    model: pin.Model,
    data: pin.Data,
    frame: _ArmFrame,
    names: tuple[str, str],
    link_names: tuple[str, str],
    q_offset: np.ndarray,
    path: Path | None,
    tol_angle: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The bodies' first moments about their joints, in the plane (world frame, paper q = 0);
    refuses a centre of mass off the arm's line."""
    u1 = frame.u1

    def first_moment(j: int, origin: np.ndarray) -> np.ndarray:
        inertia = model.inertias[j]
        c = data.oMi[j].act(np.array(inertia.lever))
        h = inertia.mass * (c - origin)
        return h - (h @ u1) * u1

    h1 = first_moment(1, frame.p1)
    h2 = first_moment(2, frame.p2)
    for j, h, origin_name in ((1, h1, names[0]), (2, h2, names[1])):
        mass = float(model.inertias[j].mass)
        along, across = float(h @ frame.x_hat), float(h @ frame.y_hat)
        if math.hypot(along, across) <= 1e-12 * max(mass, 1.0):
            continue
        angle = math.atan2(across, along)
        if abs(angle) > tol_angle and abs(across) > 1e-12:
            offset = abs(across) / mass if mass > 0 else float("inf")
            fix = (
                f"or load with q_offset = ({q_offset[0]:.6f}, {q_offset[1] + angle:.6f}) rad"
                if j == 2
                else "the arm's mass must lie on the pivot–drum-axis line"
            )
            raise OffAxisMassError(
                f"link {link_names[j - 1]!r}: centre of mass is {offset:.4g} m off the arm's line "
                f"through joint {origin_name!r} ({math.degrees(angle):.4g}°), which adds sin "
                "terms the paper's 9-parameter model cannot express; move its <inertial> origin "
                f"onto the line, {fix}",
                path,
                link_names[j - 1],
                offset,
                angle,
            )
    return h1, h2


def _canonical_basis(K: np.ndarray, frame: _ArmFrame) -> np.ndarray:
    """B: five canonical bodies spanning the paper's structure, in each joint's local frame.

    p3 = a1 G2 / g for every physical body, so no single set of bodies gives p3 without G2:
    the inertial part (p1, p2, p3) and the gravity part (G1, G2) of Pinocchio's regressor
    are mapped separately.
    """
    z10 = np.zeros(10)
    u1l, u2l = frame.R1.T @ frame.u1, frame.R2.T @ frame.u2
    h1_body = np.concatenate([_first_moment_params(frame.R1.T @ frame.x_hat), z10])
    h2_body = np.concatenate([z10, _first_moment_params(frame.R2.T @ frame.x_hat)])
    basis_in = np.column_stack(
        [
            np.concatenate([_dyn(pin.Inertia(0.0, np.zeros(3), np.outer(u1l, u1l))), z10]),
            np.concatenate([z10, _dyn(pin.Inertia(0.0, np.zeros(3), np.outer(u2l, u2l)))]),
            h2_body,
        ]
    )
    basis_g = np.column_stack([h1_body, h2_body])
    return np.hstack(
        [
            basis_in @ np.linalg.inv(K[:3] @ basis_in),
            basis_g @ np.linalg.inv(K[3:] @ basis_g),
        ]
    )


def _known_constants(
    model: pin.Model,
    frame: _ArmFrame,
    h1: np.ndarray,
    h2: np.ndarray,
    gravity: float,
    regolith_inertia: pin.Inertia | None,
) -> tuple[KnownConstants, float]:
    """The known constants (the drum's without the regolith link) and the regolith mass."""
    u1l, u2l = frame.R1.T @ frame.u1, frame.R2.T @ frame.u2
    m_reg = h_reg = I_reg = 0.0
    if regolith_inertia is not None:
        m_reg = float(regolith_inertia.mass)
        c_reg_world = frame.R2 @ np.array(regolith_inertia.lever)
        h_reg = m_reg * float(c_reg_world @ frame.x_hat)
        I_reg = float(u2l @ _origin_inertia(regolith_inertia) @ u2l)
    constants = KnownConstants(
        m1=float(model.inertias[1].mass),
        a1=frame.a1,
        m_ex=float(model.inertias[2].mass) - m_reg,
        g=float(gravity),
        m1_lc1=float(h1 @ frame.x_hat),
        I1=float(u1l @ _origin_inertia(model.inertias[1]) @ u1l),
        drum_first_moment=float(h2 @ frame.x_hat) - h_reg,
        drum_inertia=float(u2l @ _origin_inertia(model.inertias[2]) @ u2l) - I_reg,
    )
    return constants, m_reg


def _origin_inertia(inertia: pin.Inertia) -> np.ndarray:
    """Rotational inertia about the frame's origin [kg·m²] (parallel-axis theorem)."""
    c = np.array(inertia.lever)
    return np.array(inertia.inertia) + inertia.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


def _child_link_names(model: pin.Model) -> tuple[str, str]:
    names = []
    for j in (1, 2):
        body = [f.name for f in model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY]
        names.append(body[0] if body else model.names[j])
    return names[0], names[1]


def _structure_residual(
    model: pin.Model, pi: np.ndarray, B: np.ndarray, K: np.ndarray, q_offset: np.ndarray
) -> float:
    """max over random states of |Y_π π − Y_θ K π| / (|Y_π π| + scale)."""
    rng = np.random.default_rng(0)
    data = model.createData()
    worst = 0.0
    theta_r = K @ pi
    scale = float(np.abs(theta_r).max()) + 1e-12
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, 2) - q_offset
        v = rng.uniform(-2, 2, 2)
        a = rng.uniform(-2, 2, 2)
        Y = np.array(pin.computeJointTorqueRegressor(model, data, q, v, a))
        Yg = np.array(pin.computeJointTorqueRegressor(model, data, q, 0 * v, 0 * a))
        tau = Y @ pi
        tau_theta = (Y - Yg) @ (B[:, :3] @ theta_r[:3]) + Yg @ (B[:, 3:] @ theta_r[3:])
        err = float(np.abs(tau - tau_theta).max())
        worst = max(worst, err / (float(np.abs(tau).max()) + scale))
    return worst


def describe(robot: RobotModel) -> str:
    """A human summary of the model's known constants and θ."""
    c = robot.constants
    lines = [
        f"URDF: {robot.urdf_path if robot.urdf_path else '<string>'}",
        f"joints: {robot.joint_names[0]} (q1), {robot.joint_names[1]} (q2); "
        f"q_offset = {robot.q_offset.tolist()} rad",
        f"known: m1 = {c.m1:.6g} kg, a1 = {c.a1:.6g} m, m_ex = {c.m_ex:.6g} kg, g = {c.g:.6g} m/s²",
        f"       m1·lc1 = {c.m1_lc1:.6g} kg·m, I1 = {c.I1:.6g} kg·m²",
        f"regolith: {robot.m_reg:.6g} kg (link {robot.regolith_link!r}); m2 = {robot.m2:.6g} kg",
        "θ:",
    ]
    units = ("kg·m²", "kg·m²", "kg·m²", "N·m", "N·m", "N·m·s/rad", "N·m·s/rad", "N·m", "N·m")
    for name, value, unit in zip(THETA_NAMES, robot.theta, units, strict=True):
        lines.append(f"  {name:4s} = {value:.9g} {unit}")
    return "\n".join(lines)


__all__ = [
    "EARTH_GRAVITY",
    "LUNAR_GRAVITY",
    "MARS_GRAVITY",
    "KnownConstants",
    "RobotModel",
    "describe",
    "example_robot_urdf",
    "load_model",
    "rigid_parameter_map",
    "urdf_dir",
    "urdf_path",
]
