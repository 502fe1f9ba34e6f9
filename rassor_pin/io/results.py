"""Result files, written atomically (:func:`~rassor_pin.io.jsonio.atomic_open`): a
simulation's signals (:func:`write_timeseries`, units in the column names), ``estimate``'s
``estimate.json`` and figures (:func:`write_estimate`) and its track (:func:`write_track`).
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
from .jsonio import atomic_open, write_json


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
    links = list(enumerate(result.robot.payload_links))
    names = [(k, f"m_{link}", f"excavating_{link}") for k, link in links]
    if len(links) == 1:
        names.append((0, "m_reg", "excavating"))
    std, exc = result.m_std_online, result.excavating
    m_hat, m_true = mass_history(result), result.masses_true()
    cols: list[tuple[str, np.ndarray]] = []
    for k, m, flag in names:
        cols += [(f"{m}_true_kg", m_true[:, k]), (f"{m}_hat_kg", m_hat[:, k])]
        cols += [(f"{m}_std_kg", std[:, k])] if std is not None else []
        cols += [(flag, exc[:, k].astype(float))] if exc is not None else []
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
        safe = name.replace("@", "_").replace(",", "_").replace(" ", "_")  # arm.Iyy@g: arm.Iyy_g
        cols.append((f"theta_hat_{safe}_{column_unit(unit)}", result.theta_hat[:, k]))
    cols.append(("lambda_min", lam))
    cols += _payload_columns(result)
    write_csv(path, [c[0] for c in cols], np.column_stack([c[1] for c in cols]))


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
    and ``trips.csv`` (trip, link, t_dump_s, dumped_kg, std_kg, status, reason) of
    ``estimate --track`` in ``out_dir``, atomically."""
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
        writer.writerow(["trip", "link", "t_dump_s", "dumped_kg", "std_kg", "status", "reason"])
        for d in (tr.to_dict() for tr in track.trips):
            numbers = [f"{d[k]:.10g}" for k in ("t_dump_s", "dumped_kg", "std_kg")]
            status = [d.get("status", "ok"), d.get("reason", "")]
            writer.writerow([d["trip"], d["link"], *numbers, *status])
    return [track_path, trips_path]
