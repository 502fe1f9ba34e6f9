"""Result files: JSON and CSV written atomically (a temporary name in the same folder, then
renamed), so a failure or Ctrl-C never leaves a truncated file behind.

* :func:`jsonable` turns numpy values into plain JSON types (every JSON output goes through it).
* :func:`write_timeseries` writes a simulation's signals, units in the column names.
* :func:`write_estimate` writes ``estimate``'s ``estimate.json`` and figures.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..estimation.log import LogEstimate
from ..estimation.track import MassTrack
from ..params import THETA_NAMES, THETA_UNITS, column_unit
from ..sim.simulation import SimulationResult
from ..sim.summary import mass_history, true_mass
from .jsonio import atomic_open, jsonable, write_json

__all__ = [
    "atomic_open",
    "jsonable",
    "write_csv",
    "write_estimate",
    "write_json",
    "write_timeseries",
    "write_track",
]


def write_csv(path: str | Path, header: Sequence[str], data: np.ndarray) -> None:
    """Rows of ``data`` under ``header`` (10 significant digits, NaN as an empty cell),
    atomically."""
    with atomic_open(path, newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(header))
        for row in data:
            writer.writerow(["" if not math.isfinite(x) else f"{x:.10g}" for x in row])


def write_timeseries(result: SimulationResult, path: str | Path) -> None:
    """Write every signal, one row per control period, units in the column names."""
    m_hat = mass_history(result)
    lam = (
        np.interp(result.t, result.t_lambda, result.lambda_min)
        if result.t_lambda.size
        else (np.zeros_like(result.t))
    )
    cols: list[tuple[str, np.ndarray]] = [("t_s", result.t)]
    for i in (1, 2):
        j = i - 1
        cols += [
            (f"q{i}_rad", result.q[:, j]),
            (f"dq{i}_rad_s", result.dq[:, j]),
            (f"qd{i}_rad", result.qd[:, j]),
            (f"dqd{i}_rad_s", result.dqd[:, j]),
            (f"e{i}_rad", result.e[:, j]),
            (f"q{i}_meas_rad", result.q_meas[:, j]),
            (f"dq{i}_meas_rad_s", result.dq_meas[:, j]),
            (f"tau{i}_cmd_Nm", result.tau_cmd[:, j]),
            (f"tau{i}_Nm", result.tau[:, j]),
            (f"tau{i}_meas_Nm", result.tau_meas[:, j]),
        ]
    for k, (name, unit) in enumerate(zip(THETA_NAMES, THETA_UNITS, strict=True)):
        cols.append((f"theta_hat_{name}_{column_unit(unit)}", result.theta_hat[:, k]))
    cols.append(("lambda_min", lam))
    cols.append(("m_reg_hat_kg", m_hat))
    if result.m_reg_std_online is not None:
        cols.append(("m_reg_std_kg", result.m_reg_std_online))
    cols.append(("m_reg_true_kg", true_mass(result)))
    if result.excavating is not None:
        cols.append(("excavating", result.excavating.astype(float)))
    write_csv(path, [c[0] for c in cols], np.column_stack([c[1] for c in cols]))


def write_estimate(
    estimate: LogEstimate,
    out_dir: str | Path,
    save_figures: Callable[[LogEstimate, Path], list[Path]] | None = None,
) -> list[Path]:
    """The figures (``save_figures``, e.g. :func:`rassor_pin.viz.log_figures.save_figures`)
    and then ``estimate.json`` (the object of ``--json``) in ``out_dir``: the JSON is written
    last, so it exists only if everything before it was written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = save_figures(estimate, out) if save_figures is not None else []
    path = out / "estimate.json"
    write_json(path, estimate.to_dict())
    return [path, *paths]


def write_track(track: MassTrack, out_dir: str | Path) -> list[Path]:
    """``mass_track.csv`` (t_s, m_reg_hat_kg, m_reg_std_kg, change) and ``trips.csv`` (trip,
    t_dump_s, dumped_kg, std_kg) of ``estimate --track`` in ``out_dir``, atomically."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    track_path, trips_path = out / "mass_track.csv", out / "trips.csv"
    data = np.column_stack([track.t, track.kg, track.std_kg, track.change.astype(float)])
    write_csv(track_path, ["t_s", "m_reg_hat_kg", "m_reg_std_kg", "change"], data)
    rows = np.array(
        [[tr.trip, tr.t_dump_s, tr.dumped_kg, tr.std_kg] for tr in track.trips], dtype=float
    ).reshape(-1, 4)
    write_csv(trips_path, ["trip", "t_dump_s", "dumped_kg", "std_kg"], rows)
    return [track_path, trips_path]
