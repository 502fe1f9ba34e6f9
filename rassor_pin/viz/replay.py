"""What a meshcat scene can show: a run in memory, or one read back from ``simulate --out``.

:func:`load_replay` reads the folder that ``rassor-pin simulate --out DIR`` writes;
:func:`mass_series` gives m̂_reg(t) of the default estimator
(:data:`rassor_pin.estimation.payload.DEFAULT_ESTIMATOR`, ``physical``) along θ̂(t).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from .._files import not_a_regular_file
from ..estimation import payload
from ..model.loading import LUNAR_GRAVITY, KnownConstants, RobotModel, load_model
from ..params import THETA_NAMES

__all__ = ["REQUIRED_COLUMNS", "Playable", "Replay", "load_replay", "mass_series"]

REQUIRED_COLUMNS = ("t_s", "q1_rad", "q2_rad", "qd1_rad", "qd2_rad")
"""Columns a saved run's timeseries.csv must have."""


class Playable(Protocol):
    """A run that can be shown: a :class:`~rassor_pin.sim.simulation.SimulationResult` or a
    :class:`Replay`.

    Attributes:
        t: Sample times [s], shape (n,).
        q: Joint angles (paper convention) [rad], shape (n, 2).
        qd: Desired joint angles [rad], shape (n, 2).
        theta_hat: θ̂(t), shape (n, 9).
        robot: The robot (with visual geometry, or its URDF to load it from).
    """

    @property
    def t(self) -> np.ndarray: ...
    @property
    def q(self) -> np.ndarray: ...
    @property
    def qd(self) -> np.ndarray: ...
    @property
    def theta_hat(self) -> np.ndarray: ...
    @property
    def robot(self) -> RobotModel: ...


@dataclass(frozen=True, eq=False)
class Replay:
    """A saved run read back by :func:`load_replay`.

    Attributes:
        t: Sample times [s], shape (n,).
        q: Joint angles [rad], shape (n, 2).
        qd: Desired joint angles [rad], shape (n, 2).
        theta_hat: θ̂(t), shape (n, 9) (NaN columns where the file has none).
        m_reg_hat: m̂_reg(t) [kg], shape (n,), NaN where not identifiable: the file's
            ``m_reg_hat_kg`` column, else the default estimator on θ̂(t).
        robot: The robot, loaded with visual geometry from the run's URDF and gravity.
        directory: The folder the run was read from.
        estimator: Name of the mass estimator behind ``m_reg_hat``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    theta_hat: np.ndarray
    m_reg_hat: np.ndarray
    robot: RobotModel
    directory: Path
    estimator: str = "saved"

    @property
    def duration(self) -> float:
        """Time span of the run [s]."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0


def load_replay(directory: str | Path) -> Replay:
    """Read a run saved by ``rassor-pin simulate --out DIR``.

    Reads ``DIR/summary.json`` (keys ``"urdf"``: path or null, ``"gravity_m_s2"``,
    ``"q_offset_rad"``) and ``DIR/timeseries.csv`` (columns ``t_s``, ``q1_rad``, ``q2_rad``,
    ``qd1_rad``, ``qd2_rad``, ``theta_hat_<name>`` or ``theta_hat_<name>_<unit>`` for each θ
    name, and ``m_reg_hat_kg``; other columns are ignored; empty cells or ``nan`` are NaN).
    A relative URDF path is looked up relative to DIR first, then to the working folder;
    ``"urdf": null`` means ``DIR/robot.urdf`` if it exists, else the shipped RASSOR URDF.
    A summary without ``"gravity_m_s2"`` means lunar gravity (:data:`LUNAR_GRAVITY`).

    Args:
        directory: The run's folder.

    Returns:
        The run, with its robot loaded with visual geometry.

    Raises:
        FileNotFoundError: DIR, its summary.json or its timeseries.csv is missing (or is not
            a regular file).
        ValueError: summary.json is not a JSON object, a required column is missing or the
            file has no rows.
    """
    folder = Path(directory)
    summary_path = folder / "summary.json"
    series_path = folder / "timeseries.csv"
    for path in (summary_path, series_path):
        problem = not_a_regular_file(path)
        if problem is not None:
            raise FileNotFoundError(
                f"{path}: {problem}; give the folder written by `rassor-pin simulate --out DIR`"
            )
    summary = _read_summary(summary_path)
    robot = _replay_robot(folder, summary)
    columns = _read_csv_columns(series_path)
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
    if missing:
        raise ValueError(f"{series_path}: missing column(s) {missing}; found {list(columns)}")
    t = columns["t_s"]
    if t.size == 0:
        raise ValueError(f"{series_path} has no rows")
    theta_hat = _theta_columns(columns, t.size)
    if "m_reg_hat_kg" in columns:
        m_hat = columns["m_reg_hat_kg"]
        estimator = str(summary.get("default_estimator") or "saved")
    else:
        m_hat, estimator = mass_series(theta_hat, robot.constants)
    return Replay(
        t=t,
        q=np.column_stack([columns["q1_rad"], columns["q2_rad"]]),
        qd=np.column_stack([columns["qd1_rad"], columns["qd2_rad"]]),
        theta_hat=theta_hat,
        m_reg_hat=m_hat,
        robot=robot,
        directory=folder,
        estimator=estimator,
    )


def _read_summary(path: Path) -> dict[str, Any]:
    """summary.json as a mapping; a file that is not UTF-8 JSON of an object is named."""
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ValueError(
            f"{path} is not UTF-8 text: give a summary.json that simulate wrote"
        ) from None
    except json.JSONDecodeError as exc:
        raise ValueError(
            f"{path} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); "
            "give the folder written by `rassor-pin simulate --out DIR`"
        ) from None
    if not isinstance(summary, dict):
        raise ValueError(f"{path} holds a JSON {type(summary).__name__}, not an object")
    return summary


def _replay_robot(folder: Path, summary: dict[str, Any]) -> RobotModel:
    """The run's robot with visual geometry: its URDF, gravity and q offset."""
    urdf = summary.get("urdf")
    urdf_file: Path | None = None
    if urdf:
        candidate = Path(str(urdf))
        if not candidate.is_absolute() and (folder / candidate).is_file():
            candidate = folder / candidate
        urdf_file = candidate
    elif (folder / "robot.urdf").is_file():
        urdf_file = folder / "robot.urdf"
    gravity = summary.get("gravity_m_s2")
    q_offset = summary.get("q_offset_rad") or (0.0, 0.0)
    try:
        g = LUNAR_GRAVITY if gravity is None else float(gravity)
        offset = tuple(float(v) for v in q_offset)
    except (TypeError, ValueError):
        raise ValueError(
            f"{folder / 'summary.json'}: gravity_m_s2 = {gravity!r} and q_offset_rad = "
            f"{q_offset!r} must be numbers"
        ) from None
    return load_model(urdf_file, g, q_offset=offset, with_geometry=True)


def _theta_columns(columns: dict[str, np.ndarray], n: int) -> np.ndarray:
    """θ̂(t), shape (n, 9), from ``theta_hat_<name>[_<unit>]`` columns (NaN where absent)."""
    nan = np.full(n, np.nan)

    def column(name: str) -> np.ndarray:
        exact = f"theta_hat_{name}"
        for col, values in columns.items():
            if col == exact or col.startswith(exact + "_"):
                return values
        return nan

    return np.column_stack([column(n) for n in THETA_NAMES])


def _read_csv_columns(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{path} is empty") from None
        rows = [row for row in reader if row]

    def num(cell: str) -> float:
        cell = cell.strip()
        if not cell:
            return math.nan
        try:
            return float(cell)
        except ValueError:
            return math.nan

    bad = next((k for k, row in enumerate(rows) if len(row) != len(header)), None)
    if bad is not None:
        raise ValueError(
            f"{path}: data row {bad + 1} has {len(rows[bad])} cells, the header {len(header)}"
        )
    data = np.array([[num(c) for c in row] for row in rows], dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def mass_series(
    theta_hat: np.ndarray, constants: KnownConstants, estimator: str | None = None
) -> tuple[np.ndarray, str]:
    """m̂_reg(t) [kg] along θ̂(t) (shape (n, 9)) and the estimator's name (default:
    :data:`rassor_pin.estimation.payload.DEFAULT_ESTIMATOR`, what ``simulate`` reports)."""
    name = estimator or payload.DEFAULT_ESTIMATOR
    th = np.asarray(theta_hat, dtype=float)
    return np.asarray(payload.series(name, th, constants), dtype=float), name


def run_mass(run: Playable) -> tuple[np.ndarray, str]:
    """The run's own m̂_reg(t) [kg] if it has one (a saved run's column, or the online
    tracker's readings of a run whose payload changes: the sphere then fills and empties
    with the drum), else :func:`mass_series` on its θ̂(t)."""
    m = getattr(run, "m_reg_hat", None)
    if m is not None:
        return np.asarray(m, dtype=float), str(getattr(run, "estimator", "saved"))
    online = getattr(run, "m_reg_hat_online", None)
    if online is not None:
        return np.asarray(online, dtype=float), "online tracker"
    return mass_series(np.asarray(run.theta_hat, dtype=float), run.robot.constants)
