"""A run saved by ``rassor-pin simulate --out DIR``, read back for the meshcat views.

:func:`load_replay` reads ``DIR/summary.json`` (the robot: its URDF, gravity, q offset and
payload links) and ``DIR/timeseries.csv`` (q, q_d, each payload link's masses, θ̂) into a
:class:`Replay`, a :class:`~rassor_pin.viz.playback.Playback` of any robot.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import not_a_regular_file
from ..model.robot import RobotModel
from ..params import THETA_NAMES
from .playback import Playback

__all__ = ["Replay", "load_replay"]

SUMMARY = "summary.json"
SERIES = "timeseries.csv"
_WHERE = "give the folder written by `rassor-pin simulate --out DIR`"


@dataclass(frozen=True, eq=False)
class Replay(Playback):
    """A saved run read back by :func:`load_replay` (the fields of :class:`Playback`, its
    robot loaded with visual geometry), and the folder it came from."""

    directory: Path = Path(".")


def load_replay(directory: str | Path) -> Replay:
    """Read a run saved by ``rassor-pin simulate --out DIR``.

    ``DIR/summary.json``: ``"urdf"`` (path, or null: ``DIR/robot.urdf`` if it exists, else
    the shipped arm; a relative path is looked up in DIR first, then in the working folder),
    ``"gravity_m_s2"`` (default lunar), ``"q_offset"`` (or the older ``"q_offset_rad"``),
    ``"payload_links"`` and ``"parameterization"`` (optional).

    ``DIR/timeseries.csv`` (other columns are ignored; empty cells or ``nan`` are NaN):
    ``t_s``; per joint i ``q{i}_rad`` or ``q{i}_m`` and ``qd{i}_…`` (optional: no ghost); per
    payload link ``m_<link>_hat_kg``, ``m_<link>_true_kg``, ``m_<link>_std_kg`` (optional;
    a robot with one payload link may use ``m_reg_*`` instead); the paper's θ̂ as
    ``theta_hat_<name>[_<unit>]``.

    Raises:
        FileNotFoundError: DIR, its summary.json or its timeseries.csv is missing (or not a
            regular file).
        ValueError: summary.json is not a JSON object or has bad values, a required column is
            missing, or the file has no rows.
    """
    folder = Path(directory)
    for name in (SUMMARY, SERIES):
        problem = not_a_regular_file(folder / name)
        if problem is not None:
            raise FileNotFoundError(f"{folder / name}: {problem}; {_WHERE}")
    summary = _read_summary(folder / SUMMARY)
    robot = _replay_robot(folder, summary)
    columns = _read_csv_columns(folder / SERIES, _wanted)
    series = folder / SERIES
    t = _column(columns, series, "t_s")
    if t.size == 0:
        raise ValueError(f"{series} has no rows; {_WHERE}")
    q = _joints(columns, series, robot, "q", required=True)
    assert q is not None
    qd = _joints(columns, series, robot, "qd", required=False)
    m_hat, m_true, m_std = _masses(columns, robot, t.size)
    robot = _with_true_masses(robot, m_true)
    return Replay(
        t=t,
        q=q,
        qd=qd,
        m_hat=m_hat,
        m_true=m_true,
        robot=robot,
        m_std=m_std,
        theta_hat=_paper_theta(columns, summary, robot, t.size),
        estimator=_estimator(summary),
        directory=folder,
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
            f"{path} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}); {_WHERE}"
        ) from None
    if not isinstance(summary, dict):
        raise ValueError(f"{path} holds a JSON {type(summary).__name__}, not an object; {_WHERE}")
    return summary


def _replay_robot(folder: Path, summary: dict[str, Any]) -> RobotModel:
    """The run's robot with visual geometry: its URDF, gravity, q offset and payload links."""
    from ..model.loading import LUNAR_GRAVITY, load_model

    path = folder / SUMMARY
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
    key = "q_offset" if "q_offset" in summary else "q_offset_rad"
    offset = summary.get(key)
    links = summary.get("payload_links")
    try:
        g = LUNAR_GRAVITY if gravity is None else float(gravity)
        q_offset = None if offset is None else tuple(float(v) for v in offset)
    except (TypeError, ValueError):
        raise ValueError(
            f"{path}: gravity_m_s2 = {gravity!r} and {key} = {offset!r} must be a number and a "
            "list of numbers (one per joint)"
        ) from None
    if links is not None and not (
        isinstance(links, list) and all(isinstance(x, str) for x in links)
    ):
        raise ValueError(f"{path}: payload_links = {links!r} must be a list of link names")
    return load_model(urdf_file, g, q_offset=q_offset, payload_links=links, with_geometry=True)


def _wanted(name: str) -> bool:
    """The columns a replay reads: time, q, q_d, the masses and θ̂."""
    return name == "t_s" or name.startswith(("q", "m_", "theta_hat_"))


def _column(columns: dict[str, np.ndarray], path: Path, name: str) -> np.ndarray:
    if name not in columns:
        raise ValueError(f"{path}: missing column {name!r}; found {list(columns)[:12]} …; {_WHERE}")
    return columns[name]


def _joints(
    columns: dict[str, np.ndarray], path: Path, robot: RobotModel, prefix: str, required: bool
) -> np.ndarray | None:
    """Per joint ``{prefix}{i}_{unit}`` (or without the unit), shape (n, N)."""
    out = []
    for i, unit in enumerate(robot.joint_units, start=1):
        names = (f"{prefix}{i}_{unit}", f"{prefix}{i}")
        col = next((columns[n] for n in names if n in columns), None)
        if col is None:
            if not required:
                return None
            raise ValueError(
                f"{path}: missing column {names[0]!r} ({robot.name} has {robot.nv} joints "
                f"{list(robot.joint_names)}); {_WHERE}"
            )
        out.append(col)
    return np.column_stack(out)


def _masses(
    columns: dict[str, np.ndarray], robot: RobotModel, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(m̂, true m, σ) per payload link, each (n, P): the ``m_<link>_*_kg`` columns (or
    ``m_reg_*`` of a one-link robot); m̂ NaN and the URDF's true mass where absent."""
    links = robot.payload_links
    P = len(links)
    m_hat = np.full((n, P), np.nan)
    m_true = np.tile([p.mass for p in robot.payloads], (n, 1)).astype(float).reshape(n, P)
    m_std = np.full((n, P), np.nan)
    seen_std = False
    for k, link in enumerate(links):
        names = [f"m_{link}"] + (["m_reg"] if P == 1 else [])
        for base in names:
            if f"{base}_hat_kg" in columns:
                m_hat[:, k] = columns[f"{base}_hat_kg"]
                if f"{base}_true_kg" in columns:
                    m_true[:, k] = columns[f"{base}_true_kg"]
                if f"{base}_std_kg" in columns:
                    m_std[:, k], seen_std = columns[f"{base}_std_kg"], True
                break
    return m_hat, m_true, m_std if seen_std else None


def _with_true_masses(robot: RobotModel, m_true: np.ndarray) -> RobotModel:
    """The robot with its payload masses at the run's first true masses."""
    if not robot.payloads or not np.all(np.isfinite(m_true[0])):
        return robot
    first = {p.name: float(max(m_true[0, k], 0.0)) for k, p in enumerate(robot.payloads)}
    if all(abs(first[p.name] - p.mass) <= 1e-12 for p in robot.payloads):
        return robot
    return robot.with_payload_masses(first)


def _paper_theta(
    columns: dict[str, np.ndarray], summary: dict[str, Any], robot: RobotModel, n: int
) -> np.ndarray | None:
    """The paper's θ̂(t), (n, 9), when the run was in it (``theta_hat_<name>[_<unit>]``)."""
    kind = summary.get("parameterization", "paper")
    if kind != "paper" or robot.paper is None:
        return None
    cols = []
    for name in THETA_NAMES:
        exact = f"theta_hat_{name}"
        col = next((v for c, v in columns.items() if c == exact or c.startswith(exact + "_")), None)
        if col is None:
            return None
        cols.append(col)
    return np.column_stack(cols).reshape(n, len(THETA_NAMES))


def _estimator(summary: dict[str, Any]) -> str:
    payloads = summary.get("payloads")
    if isinstance(payloads, dict) and payloads:
        first = next(iter(payloads.values()))
        if isinstance(first, dict) and first.get("estimator"):
            return str(first["estimator"])
    return str(summary.get("default_estimator") or "saved")


def _read_csv_columns(path: Path, wanted: Callable[[str], bool]) -> dict[str, np.ndarray]:
    """The ``wanted`` columns of a CSV file by header name (empty cells: NaN): numpy's fast
    reader, or, for a file it refuses, the csv module (which names the bad row)."""
    try:
        text = path.read_text(encoding="utf-8").replace("\r\n", "\n")
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not UTF-8 text; {_WHERE}") from None
    first, _, body = text.partition("\n")
    header = [h.strip() for h in first.split(",")]
    if not first.strip():
        raise ValueError(f"{path} is empty; {_WHERE}")
    idx = [i for i, name in enumerate(header) if wanted(name)]
    body = "\n" + body.strip("\n") + "\n"
    if not idx or body == "\n\n":
        return {header[i]: np.zeros(0) for i in idx}
    filled = body.replace(",,", ",nan,").replace(",,", ",nan,")
    filled = filled.replace("\n,", "\nnan,").replace(",\n", ",nan\n")
    try:
        data = np.loadtxt(io.StringIO(filled), delimiter=",", usecols=idx, ndmin=2)
        if any(line.count(",") != len(header) - 1 for line in body.strip("\n").split("\n")):
            raise ValueError("ragged rows")
    except ValueError:
        data = _slow_columns(path, header, body, idx)
    return {header[i]: data[:, k] for k, i in enumerate(idx)}


def _slow_columns(path: Path, header: list[str], body: str, idx: list[int]) -> np.ndarray:
    """The columns ``idx`` with the csv module: any non-numeric cell is NaN, a row of another
    length than the header is refused."""
    rows = [row for row in csv.reader(io.StringIO(body)) if row]
    bad = next((k for k, row in enumerate(rows) if len(row) != len(header)), None)
    if bad is not None:
        raise ValueError(
            f"{path}: data row {bad + 1} has {len(rows[bad])} cells, the header {len(header)}"
        )

    def num(cell: str) -> float:
        try:
            return float(cell) if cell.strip() else math.nan
        except ValueError:
            return math.nan

    return np.array([[num(row[i]) for i in idx] for row in rows], dtype=float).reshape(-1, len(idx))
