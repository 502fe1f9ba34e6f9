"""Where URDF files are: the shipped ones, example-robot-data's (found through the installed
distribution's file list: its wheel has no Python loader), a user's; reading one safely."""

from __future__ import annotations

import importlib.metadata
import sys
from pathlib import Path

from ..exceptions import UrdfParseError, input_file_problem

DEFAULT_URDF = "rassor.urdf"
"""The paper's robot, loaded when no URDF is given."""


def urdf_dir() -> Path:
    """The folder of the shipped URDFs: ``urdf/`` of a source checkout, or
    ``<prefix>/share/rassor-pin/urdf`` of an installed package."""
    candidates = [Path(__file__).resolve().parents[2] / "urdf"]
    candidates.append(Path(sys.prefix) / "share" / "rassor-pin" / "urdf")
    if found := [c for c in candidates if (c / DEFAULT_URDF).is_file()]:
        return found[0]
    looked = ", ".join(str(c) for c in candidates)
    msg = f"the shipped URDFs were not found (looked in {looked}); reinstall: `pip install .`"
    raise UrdfParseError(msg)


def urdf_path(name: str = DEFAULT_URDF) -> Path:
    """Path of a shipped URDF, e.g. ``urdf_path("rassor_drum.urdf")``."""
    return urdf_dir() / name


def resolve_urdf(value: str | Path | None) -> Path:
    """The file a URDF argument names: the shipped default for ``None``, a shipped URDF for a
    bare name that is not in the working folder, else the path itself (made absolute)."""
    if value is None:
        return urdf_path()
    path = Path(value)
    if not path.exists() and path.name == str(value) and urdf_path(str(value)).is_file():
        return urdf_path(str(value))
    return path.resolve()


def example_robot_data_dir() -> Path:
    """The ``share`` folder of the example-robot-data package (robots/ lives below it)."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError as exc:
        msg = "example-robot-data is not installed; `pip install example-robot-data`"
        raise UrdfParseError(msg) from exc
    for f in files:
        if {"example-robot-data", "robots"} <= set(Path(str(f)).parts):
            full = Path(str(f.locate()))
            return Path(*full.parts[: full.parts.index("example-robot-data")])
    raise UrdfParseError("example-robot-data is installed but ships no robots/ folder")


def example_robot_urdf(relative: str) -> Path:
    """Path of a URDF of example-robot-data, e.g. ``"ur_description/urdf/ur5_robot.urdf"``."""
    path = example_robot_data_dir() / "example-robot-data" / "robots" / relative
    if not path.is_file():
        raise UrdfParseError(f"no such example-robot-data file: {path}")
    return path


def read_urdf_file(path: Path, hint: str = "give the path of a .urdf file") -> str:
    """The text of a URDF file: refuses a missing path, a folder, a FIFO or device, a binary
    file and text that is not UTF-8 (a byte-order mark is skipped)."""
    if (problem := input_file_problem(path)) is not None:
        raise UrdfParseError(f"{problem}; {hint}", path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UrdfParseError(f"cannot be read ({exc.strerror or exc}); {hint}", path) from exc
    if b"\x00" in data:
        raise UrdfParseError(f"is a binary file (it holds NUL bytes), not URDF text; {hint}", path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        msg = f"cannot be read as UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8"
        raise UrdfParseError(msg, path) from exc
