"""Result files: JSON and CSV written atomically (a temporary name in the same folder, then
renamed), so a failure or Ctrl-C never leaves a truncated file behind.

* :func:`jsonable` turns numpy values into plain JSON types (every JSON output goes through it).
* :func:`write_timeseries` writes a simulation's signals, units in the column names.
* :func:`write_estimate` writes ``estimate``'s ``estimate.json`` and figures.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..estimation.log import LogEstimate
from ..params import THETA_NAMES, THETA_UNITS, column_unit
from ..sim.simulation import SimulationResult
from ..sim.summary import mass_history

__all__ = [
    "atomic_open",
    "jsonable",
    "write_csv",
    "write_estimate",
    "write_json",
    "write_timeseries",
]


@contextlib.contextmanager
def atomic_open(path: str | Path, newline: str | None = None) -> Iterator[IO[str]]:
    """Open a text file for writing under a temporary name in the same folder; renamed onto
    ``path`` when the block ends without an exception, removed otherwise."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline=newline) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def jsonable(value: Any) -> Any:
    """Plain JSON types: numpy → Python, non-finite floats → ``None`` (for every JSON output)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str | Path, obj: Any) -> None:
    """``obj`` as indented JSON (non-finite floats as ``null``), atomically."""
    with atomic_open(path) as fh:
        fh.write(json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n")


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
    write_csv(path, [c[0] for c in cols], np.column_stack([c[1] for c in cols]))


def write_estimate(estimate: LogEstimate, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """The figures and then ``estimate.json`` (the object of ``--json``) in ``out_dir``
    (JSON last: it exists only if everything before it was written)."""
    from ..viz.log_figures import save_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = save_figures(estimate, out) if figures else []
    path = out / "estimate.json"
    write_json(path, estimate.to_dict())
    return [path, *paths]
