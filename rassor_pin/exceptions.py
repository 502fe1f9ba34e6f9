"""Errors raised by rassor-pin.

Every error is a :class:`RassorError`; each kind of failure has its own subclass that
carries the offending values as attributes. Where the failure is a bad value given by the
user, the subclass also inherits :class:`ValueError`. Messages say what to change.
"""

from __future__ import annotations

import stat
from pathlib import Path
from typing import Any


class RassorError(Exception):
    """Base class of every error raised by rassor-pin."""


# --- URDF and model structure -------------------------------------------------------------


class UrdfError(RassorError, ValueError):
    """A URDF that cannot be used.

    Attributes:
        path: The URDF file (or ``None`` for a URDF given as a string).
    """

    def __init__(self, message: str, path: str | Path | None = None) -> None:
        self.path = None if path is None else Path(path)
        where = f"{self.path}: " if self.path is not None else ""
        super().__init__(where + message)


class PayloadLinkError(UrdfError):
    """A payload link that the robot does not have, or that cannot hold a payload.

    Attributes:
        link: The link named.
    """

    def __init__(self, message: str, path: str | Path | None = None, link: str = "") -> None:
        super().__init__(message, path)
        self.link = link


class UrdfParseError(UrdfError):
    """The file is missing, unreadable or not well-formed URDF/XML (e.g. truncated)."""


class JointStructureError(UrdfError):
    """Not exactly two actuated revolute joints in one chain (or a ``continuous`` joint).

    Attributes:
        joints: Names of the offending joints.
    """

    def __init__(self, message: str, path: str | Path | None = None, joints: tuple[str, ...] = ()):
        self.joints = joints
        super().__init__(message, path)


class AxisError(UrdfError):
    """Joint axes that are not parallel (same direction), or whose sign flips G's sign.

    Attributes:
        joint: The joint whose axis is wrong.
        axis: Its axis in the world frame (unit vector).
    """

    def __init__(self, message: str, path: str | Path | None, joint: str, axis: Any):
        self.joint = joint
        self.axis = axis
        super().__init__(message, path)


class GravityPlaneError(UrdfError):
    """Gravity (world -z) is not in the plane of motion, or the arm is not horizontal at q = 0.

    Attributes:
        joint: The joint concerned.
        value: The offending quantity (cosine or angle [rad]).
    """

    def __init__(self, message: str, path: str | Path | None, joint: str, value: float):
        self.joint = joint
        self.value = value
        super().__init__(message, path)


class OffAxisMassError(UrdfError):
    """A centre of mass off the link's axis: dynamics with sin terms the 9-parameter θ lacks.

    Attributes:
        link: The body (Pinocchio joint's child link) whose centre of mass is off-axis.
        offset_m: Distance of the centre of mass from the link's axis line [m].
        angle_rad: Angle of the centre of mass off the axis line [rad].
    """

    def __init__(
        self, message: str, path: str | Path | None, link: str, offset_m: float, angle_rad: float
    ):
        self.link = link
        self.offset_m = offset_m
        self.angle_rad = angle_rad
        super().__init__(message, path)


class UrdfMismatchError(UrdfError):
    """Pinocchio's URDF parser read a number differently from the file (or dropped it).

    Pinocchio's parser (urdfdom) silently drops an element it cannot read (a number with a
    trailing space, an XML entity, text); the model would then use other numbers than the
    ones validated.

    Attributes:
        element: The link or joint concerned.
        attribute: What differs, e.g. ``"mass"``, ``"inertia"``, ``"origin"``, ``"axis"``.
        file_value: The value written in the file.
        model_value: The value in Pinocchio's model.
    """

    def __init__(
        self,
        message: str,
        path: str | Path | None,
        element: str,
        attribute: str,
        file_value: Any,
        model_value: Any,
    ):
        self.element = element
        self.attribute = attribute
        self.file_value = file_value
        self.model_value = model_value
        super().__init__(message, path)


class MissingInertiaError(UrdfError):
    """A moving link has no ``<inertial>`` element.

    Attributes:
        link: The link without inertia.
    """

    def __init__(self, message: str, path: str | Path | None, link: str):
        self.link = link
        super().__init__(message, path)


class NonPhysicalParameterError(RassorError, ValueError):
    """A physical parameter outside its physical range (negative mass, g <= 0, ...).

    Attributes:
        name: The parameter's name.
        value: The value given.
    """

    def __init__(self, message: str, name: str, value: Any):
        self.name = name
        self.value = value
        super().__init__(message)


# --- scenarios, logs, runs ----------------------------------------------------------------


class ScenarioError(RassorError, ValueError):
    """A scenario (TOML file or settings) with an unknown key or a bad value.

    Attributes:
        key: Dotted key, e.g. ``"gains.k"``.
        value: The value given.
        path: The scenario file, if any.
    """

    def __init__(self, message: str, key: str, value: Any = None, path: str | Path | None = None):
        self.key = key
        self.value = value
        self.path = None if path is None else Path(path)
        where = f"{self.path}: " if self.path is not None else ""
        super().__init__(f"{where}[{key}] {message}")


class LogError(RassorError, ValueError):
    """A logged-data file that cannot be used as it is.

    Attributes:
        path: The log file.
        column: The offending column, if any.
        row: The 1-based data row (after the header), if any.
        value: The offending value, if any.
    """

    def __init__(
        self,
        message: str,
        path: str | Path | None = None,
        column: str | None = None,
        row: int | None = None,
        value: Any = None,
    ):
        self.path = None if path is None else Path(path)
        self.column = column
        self.row = row
        self.value = value
        where = f"{self.path}: " if self.path is not None else ""
        super().__init__(where + message)


class OutputExistsError(RassorError, FileExistsError):
    """An output file that exists already (nothing the user gave is overwritten).

    Attributes:
        path: The existing file.
    """

    def __init__(self, message: str, path: str | Path):
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


class OutputWriteError(RassorError, OSError):
    """An output file that could not be written (full disk, size limit, permission, read-only
    or busy file system); nothing is left half-written.

    Attributes:
        path: The file.
        cause: The operating system's error (``errno``, ``strerror``).
    """

    def __init__(self, message: str, path: str | Path, cause: OSError):
        self.path, self.cause = Path(path), cause
        super().__init__(f"{self.path}: {message}")


class SimulationDivergedError(RassorError, RuntimeError):
    """The closed loop left any physical range (non-finite or runaway state).

    Attributes:
        t: Simulation time at which divergence was detected [s].
        q: Joint angles at that time [rad].
        dq: Joint velocities at that time [rad/s].
        theta_hat: Parameter estimate at that time.
    """

    def __init__(self, message: str, t: float, q: Any, dq: Any, theta_hat: Any):
        self.t = t
        self.q = q
        self.dq = dq
        self.theta_hat = theta_hat
        super().__init__(message)


def input_file_problem(path: Path) -> str | None:
    """Why ``path`` cannot be read as an input file, or ``None`` if it is a regular file.

    A folder, a FIFO, a socket or a device is named as such (opening a FIFO would block), a
    missing path as missing.
    """
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:
        return f"cannot be accessed ({exc.strerror or exc})"
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a folder, not a file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), not a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, not a regular file"
    return "is not a regular file"
