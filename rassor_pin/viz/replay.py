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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._files import not_a_regular_file
from ..model.robot import RobotModel
from ..params import THETA_NAMES
from .playback import Playback

__all__ = ["Replay", "load_replay"]

SUMMARY, SERIES = "summary.json", "timeseries.csv"
_WHERE = "give the folder written by `rassor-pin simulate --out DIR`"


@dataclass(frozen=True, eq=False)
class Replay(Playback):
    """A saved run read back by :func:`load_replay` (a :class:`Playback` whose robot has its
    visual geometry) and the folder it came from."""

    directory: Path = Path(".")


def load_replay(directory: str | Path) -> Replay:
    """Read a run saved by ``rassor-pin simulate --out DIR``.

    ``DIR/summary.json``: ``"urdf"`` (path, or null: ``DIR/robot.urdf`` if it exists, else the
    shipped arm; a relative path is looked up in DIR first, then in the working folder),
    ``"gravity_m_s2"`` (default lunar), ``"q_offset"`` (or the older ``"q_offset_rad"``),
    ``"payload_links"`` and ``"parameterization"`` (optional).

    ``DIR/timeseries.csv`` (other columns ignored; empty cells or ``nan`` are NaN): ``t_s``;
    per joint i ``q{i}_rad`` or ``q{i}_m`` and ``qd{i}_…`` (optional: no ghost); per payload
    link ``m_<link>_hat_kg``, ``m_<link>_true_kg``, ``m_<link>_std_kg`` (optional; one payload
    link may use ``m_reg_*``); the paper's θ̂ as ``theta_hat_<name>[_<unit>]``.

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
    series = folder / SERIES
    columns = _read_columns(series)
    if "t_s" not in columns:
        raise ValueError(f"{series}: missing column 't_s'; found {list(columns)[:12]} …; {_WHERE}")
    t = columns["t_s"]
    if t.size == 0:
        raise ValueError(f"{series} has no rows; {_WHERE}")
    q = _joints(columns, series, robot, "q", required=True)
    qd = _joints(columns, series, robot, "qd", required=False)
    m_hat, m_true, m_std = _masses(columns, robot, t.size)
    if robot.payloads and np.all(np.isfinite(m_true[0])):  # the run's first true masses
        first = {p.name: float(max(m_true[0, k], 0.0)) for k, p in enumerate(robot.payloads)}
        if any(abs(first[p.name] - p.mass) > 1e-12 for p in robot.payloads):
            robot = robot.with_payload_masses(first)
    payloads = summary.get("payloads")
    first_link = next(iter(payloads.values()), None) if isinstance(payloads, dict) else None
    estimator = first_link.get("estimator") if isinstance(first_link, dict) else None
    return Replay(
        t=t,
        q=q,  # type: ignore[arg-type]
        qd=qd,
        m_hat=m_hat,
        m_true=m_true,
        robot=robot,
        m_std=m_std,
        theta_hat=_paper_theta(columns, summary, robot, t.size),
        estimator=str(estimator or summary.get("default_estimator") or "saved"),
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
        where = f"line {exc.lineno}, column {exc.colno}: {exc.msg}"
        raise ValueError(f"{path} is not valid JSON ({where}); {_WHERE}") from None
    if not isinstance(summary, dict):
        raise ValueError(f"{path} holds a JSON {type(summary).__name__}, not an object; {_WHERE}")
    return summary


def _replay_robot(folder: Path, summary: dict[str, Any]) -> RobotModel:
    """The run's robot with visual geometry: its URDF, gravity, q offset and payload links."""
    from ..model.loading import LUNAR_GRAVITY, load_model

    urdf, urdf_file = summary.get("urdf"), None
    if urdf:
        urdf_file = Path(str(urdf))
        if not urdf_file.is_absolute() and (folder / urdf_file).is_file():
            urdf_file = folder / urdf_file
    elif (folder / "robot.urdf").is_file():
        urdf_file = folder / "robot.urdf"
    gravity = summary.get("gravity_m_s2")
    key = "q_offset" if "q_offset" in summary else "q_offset_rad"
    offset, links = summary.get(key), summary.get("payload_links")
    try:
        g = LUNAR_GRAVITY if gravity is None else float(gravity)
        q_offset = None if offset is None else tuple(float(v) for v in offset)
    except (TypeError, ValueError):
        raise ValueError(
            f"{folder / SUMMARY}: gravity_m_s2 = {gravity!r} and {key} = {offset!r} must be a "
            "number and a list of numbers (one per joint)"
        ) from None
    if links is not None and not (
        isinstance(links, list) and all(isinstance(x, str) for x in links)
    ):
        raise ValueError(
            f"{folder / SUMMARY}: payload_links = {links!r} must be a list of link names"
        )
    return load_model(urdf_file, g, q_offset=q_offset, payload_links=links, with_geometry=True)


def _joints(
    columns: dict[str, np.ndarray], path: Path, robot: RobotModel, prefix: str, required: bool
) -> np.ndarray | None:
    """Per joint ``{prefix}{i}_{unit}`` (or without the unit), shape (n, N)."""
    out = []
    for i, unit in enumerate(robot.joint_units, start=1):
        names = (f"{prefix}{i}_{unit}", f"{prefix}{i}")
        col = next((columns[n] for n in names if n in columns), None)
        if col is None and not required:
            return None
        if col is None:
            raise ValueError(
                f"{path}: missing column {names[0]!r} ({robot.name} has {robot.nv} joints "
                f"{list(robot.joint_names)}); {_WHERE}"
            )
        out.append(col)
    return np.column_stack(out)


def _masses(
    columns: dict[str, np.ndarray], robot: RobotModel, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(m̂, true m, σ) per payload link, each (n, P), from ``m_<link>_*_kg`` (or ``m_reg_*``
    of a one-link robot); m̂ NaN and the URDF's true mass where absent."""
    P = len(robot.payloads)
    m_hat, m_std = np.full((n, P), np.nan), np.full((n, P), np.nan)
    m_true = np.tile([p.mass for p in robot.payloads], (n, 1)).astype(float).reshape(n, P)
    seen_std = False
    for k, link in enumerate(robot.payload_links):
        base = next(
            (b for b in [f"m_{link}"] + ["m_reg"] * (P == 1) if f"{b}_hat_kg" in columns), None
        )
        if base is None:
            continue
        m_hat[:, k] = columns[f"{base}_hat_kg"]
        m_true[:, k] = columns.get(f"{base}_true_kg", m_true[:, k])
        if f"{base}_std_kg" in columns:
            m_std[:, k], seen_std = columns[f"{base}_std_kg"], True
    return m_hat, m_true, m_std if seen_std else None


def _paper_theta(
    columns: dict[str, np.ndarray], summary: dict[str, Any], robot: RobotModel, n: int
) -> np.ndarray | None:
    """The paper's θ̂(t), (n, 9), when the run was in it (``theta_hat_<name>[_<unit>]``)."""
    if summary.get("parameterization", "paper") != "paper" or robot.paper is None:
        return None
    cols = []
    for name in THETA_NAMES:
        exact = f"theta_hat_{name}"
        col = next((v for c, v in columns.items() if c == exact or c.startswith(exact + "_")), None)
        if col is None:
            return None
        cols.append(col)
    return np.column_stack(cols).reshape(n, len(THETA_NAMES))


def _read_columns(path: Path) -> dict[str, np.ndarray]:
    """The columns a replay reads (time, q, q_d, masses, θ̂) by header name, empty cells NaN:
    numpy's fast reader, or, for a file it refuses, the csv module (non-numeric cells NaN; a
    row of another length than the header is refused, naming it)."""
    try:
        text = path.read_text(encoding="utf-8").replace("\r\n", "\n")
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not UTF-8 text; {_WHERE}") from None
    first, _, body = text.partition("\n")
    if not first.strip():
        raise ValueError(f"{path} is empty; {_WHERE}")
    header = [h.strip() for h in first.split(",")]
    idx = [i for i, h in enumerate(header) if h == "t_s" or h.startswith(("q", "m_", "theta_hat_"))]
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
        rows = [row for row in csv.reader(io.StringIO(body)) if row]
        bad = next((k for k, row in enumerate(rows) if len(row) != len(header)), None)
        if bad is not None:
            raise ValueError(
                f"{path}: data row {bad + 1} has {len(rows[bad])} cells, the header {len(header)}"
            ) from None
        data = np.array([[_number(row[i]) for i in idx] for row in rows], dtype=float)
    return {header[i]: data.reshape(-1, len(idx))[:, k] for k, i in enumerate(idx)}


def _number(cell: str) -> float:
    try:
        return float(cell) if cell.strip() else math.nan
    except ValueError:
        return math.nan
