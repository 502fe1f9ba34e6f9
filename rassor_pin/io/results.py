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
from typing import Any

import numpy as np

from ..params import EFFORT_COLUMN_SUFFIX, column_unit
from ..sim.simulation import SimulationResult
from ..sim.summary import mass_history
from .jsonio import atomic_open, jsonable, write_json

__all__ = [
    "atomic_open",
    "jsonable",
    "signal_columns",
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


def signal_columns(result: SimulationResult) -> list[tuple[str, np.ndarray]]:
    """The joint signals of a run as (column name, values): per joint i (units by joint type:
    rad or m) q{i}, dq{i}, qd{i}, dqd{i}, e{i}, the measured q and q̇, and the commanded,
    applied and measured torques (N·m or N)."""
    cols: list[tuple[str, np.ndarray]] = [("t_s", result.t)]
    for j, unit in enumerate(result.robot.joint_units):
        i, ru, tu = j + 1, f"{unit}_s", EFFORT_COLUMN_SUFFIX[unit]
        cols += [
            (f"q{i}_{unit}", result.q[:, j]),
            (f"dq{i}_{ru}", result.dq[:, j]),
            (f"qd{i}_{unit}", result.qd[:, j]),
            (f"dqd{i}_{ru}", result.dqd[:, j]),
            (f"e{i}_{unit}", result.e[:, j]),
            (f"q{i}_meas_{unit}", result.q_meas[:, j]),
            (f"dq{i}_meas_{ru}", result.dq_meas[:, j]),
            (f"tau{i}_cmd_{tu}", result.tau_cmd[:, j]),
            (f"tau{i}_{tu}", result.tau[:, j]),
            (f"tau{i}_meas_{tu}", result.tau_meas[:, j]),
        ]
    return cols


def _payload_columns(result: SimulationResult) -> list[tuple[str, np.ndarray]]:
    """Per payload link: m_<link>_true_kg, m_<link>_hat_kg, m_<link>_std_kg (the tracker's),
    excavating_<link>; a robot with one payload link also gets the paper route's m_reg_*."""
    links = result.robot.payload_links
    m_hat = mass_history(result)
    m_true = result.masses_true()
    cols: list[tuple[str, np.ndarray]] = []
    for k, link in enumerate(links):
        cols += [(f"m_{link}_true_kg", m_true[:, k]), (f"m_{link}_hat_kg", m_hat[:, k])]
        if result.m_std_online is not None:
            cols.append((f"m_{link}_std_kg", result.m_std_online[:, k]))
        if result.excavating is not None:
            cols.append((f"excavating_{link}", result.excavating[:, k].astype(float)))
    if len(links) == 1:
        cols += [("m_reg_true_kg", m_true[:, 0]), ("m_reg_hat_kg", m_hat[:, 0])]
        if result.m_std_online is not None:
            cols.append(("m_reg_std_kg", result.m_std_online[:, 0]))
        if result.excavating is not None:
            cols.append(("excavating", result.excavating[:, 0].astype(float)))
    return cols


def write_timeseries(result: SimulationResult, path: str | Path) -> None:
    """Write every signal, one row per control period, units in the column names: the joint
    signals (:func:`signal_columns`), θ̂ (``theta_hat_<name>_<unit>``), λ_min and the payload
    masses (:func:`_payload_columns`)."""
    lam = (
        np.interp(result.t, result.t_lambda, result.lambda_min)
        if result.t_lambda.size
        else np.zeros_like(result.t)
    )
    cols = signal_columns(result)
    param = result.param
    for k, (name, unit) in enumerate(zip(param.names, param.units, strict=True)):
        cols.append((f"theta_hat_{_safe(name)}_{column_unit(unit)}", result.theta_hat[:, k]))
    cols.append(("lambda_min", lam))
    cols += _payload_columns(result)
    write_csv(path, [c[0] for c in cols], np.column_stack([c[1] for c in cols]))


def _safe(name: str) -> str:
    """A parameter name as a column name part (``arm.Iyy@g`` → ``arm.Iyy_g``)."""
    return name.replace("@", "_").replace(",", "_").replace(" ", "_")


def write_estimate(
    estimate: Any,
    out_dir: str | Path,
    save_figures: Callable[[Any, Path], list[Path]] | None = None,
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


def write_track(track: Any, out_dir: str | Path) -> list[Path]:
    """``mass_track.csv`` (t_s, then per link m_<link>_hat_kg, m_<link>_std_kg, change_<link>)
    and ``trips.csv`` (trip, link, t_dump_s, dumped_kg, std_kg, status) of ``estimate --track``
    in ``out_dir``, atomically."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    track_path, trips_path = out / "mass_track.csv", out / "trips.csv"
    header, cols = ["t_s"], [track.t]
    for k, link in enumerate(track.links):
        header += [f"m_{link}_hat_kg", f"m_{link}_std_kg", f"change_{link}"]
        cols += [track.kg[:, k], track.std_kg[:, k], track.change[:, k].astype(float)]
    write_csv(track_path, header, np.column_stack(cols))
    with atomic_open(trips_path, newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["trip", "link", "t_dump_s", "dumped_kg", "std_kg", "status"])
        for tr in track.trips:
            d = tr.to_dict()
            writer.writerow(
                [
                    d["trip"],
                    d["link"],
                    f"{d['t_dump_s']:.10g}",
                    f"{d['dumped_kg']:.10g}",
                    f"{d['std_kg']:.10g}",
                    d.get("status", "ok"),
                ]
            )
    return [track_path, trips_path]
