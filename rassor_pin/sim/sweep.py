"""Monte Carlo sweeps: many closed-loop runs over seeds and scenario fields, in parallel.

One run is a pure function of (scenario, seed) → one row (:func:`run_one`), picklable, so a sweep
runs the same on the machine's cores (a process pool) or on a Dask cluster (extra ``dask``). A
row holds the swept fields (units in the column names), the seed, the first payload link's true
mass (``m_reg_true_kg``) and, for every estimator that applies (:func:`rassor_pin.estimation.
estimators.estimate_all`, on the history stack rebuilt with torque-offset and drift columns) and
every baseline (``static`` weighing at rest on the paper's structure; ``gradient``, no ICL term,
with ``gradient=True``), ``<name>_kg``, ``_std_kg``, ``_identifiable`` and ``_error_g``; a robot
with more payload links has ``physical`` per link too (``physical@<link>_kg``, …).
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.regressor import Regressor
from ..estimation.estimators import DEFAULT_ESTIMATOR, estimate_all
from ..estimation.payload_model import PayloadModel
from ..estimation.physical import MassEstimate, physical_masses
from ..estimation.windows import rebuild_stack
from ..exceptions import RassorError, ScenarioError
from .baselines import gradient_only, static_weighing
from .scenario import Scenario, apply_overrides, check_cost, default_scenario, run_scenario
from .scenario_parse import parse_scenario

__all__ = ["BASELINES", "FIELD_UNITS", "SweepTask", "column_name", "columns", "error_names",
           "expand_grid", "make_tasks", "parse_set", "plot_errors", "run_one", "run_sweep",
           "run_task", "setting_label", "sweep_settings", "write_csv"]  # fmt: skip

FIELD_UNITS: dict[str, str] = {
    "robot.gravity": "m_s2", "robot.regolith_mass": "kg", "robot.q_offset": "rad",
    "gains.window": "s", "gains.alpha": "1_s", "gains.data_gain": "1_s", "initial.q": "rad",
    "initial.dq": "rad_s", "run.duration": "s", "run.rate": "Hz", "sensors.q_noise_std": "rad",
    "sensors.dq_noise_std": "rad_s", "sensors.tau_noise_std": "Nm", "sensors.tau_bias": "Nm",
    "sensors.tau_drift": "Nm_s", "sensors.encoder_counts_per_rev": "counts",
    "sensors.velocity_filter_hz": "Hz", "actuators.tau_limit": "Nm",
}  # fmt: skip
"""Units appended to the column name of a swept field (``sensors.tau_noise_std_Nm``)."""

BASELINES = ("static", "gradient")
"""Names of the baseline columns."""

_PAIRS = {"robot.q_offset", "initial.q", "initial.dq"}
"""Fields that hold one number per joint: a single value is given to every joint (the sensor
and actuator lists take one number for all themselves)."""


def column_name(key: str) -> str:
    """The CSV column of a swept field: the dotted key with its unit (``robot.gravity_m_s2``)."""
    unit = FIELD_UNITS.get(key)
    return f"{key}_{unit}" if unit else key


# --- overrides -------------------------------------------------------------------------------


def _split_values(text: str) -> list[str]:
    """Split ``a,b,[c,d]`` at the commas outside brackets."""
    out: list[str] = []
    depth, cur = 0, ""
    for ch in text:
        depth += (ch in "[(") - (ch in "])")
        if ch == "," and depth == 0:
            out, cur = [*out, cur], ""
        else:
            cur += ch
    return [v.strip() for v in [*out, cur] if v.strip()]


def _parse_value(text: str) -> Any:
    """A value of ``--set``: JSON (numbers, true/false, lists) or a bare string."""
    low = text.lower()
    if low in ("none", "null"):
        return None
    try:
        return json.loads(low if low in ("true", "false") else text)
    except json.JSONDecodeError:
        return text


def parse_set(text: str) -> tuple[str, list[Any]]:
    """``"sensors.tau_noise_std=0,0.01"`` → ``("sensors.tau_noise_std", [0, 0.01])``.

    Values are separated by commas outside brackets (``sensors.tau_bias=[0.05,0],0.05``).

    Raises:
        ScenarioError: not of the form SECTION.KEY=V1[,V2...].
    """
    if "=" not in text:
        raise ScenarioError("must be SECTION.KEY=VALUE[,VALUE...]", "--set", text)
    key, _, vals = text.partition("=")
    key = key.strip()
    if key.count(".") != 1 or not all(key.split(".")):
        raise ScenarioError(
            "the key must be SECTION.KEY, e.g. sensors.tau_noise_std", "--set", text
        )
    values = [_parse_value(v) for v in _split_values(vals)]
    if not values:
        raise ScenarioError("needs at least one value", "--set", text)
    return key, values


def expand_grid(sets: Sequence[tuple[str, Sequence[Any]]]) -> list[dict[str, Any]]:
    """The Cartesian product of the swept values: one dict {key: value} per grid point."""
    keys = [k for k, _ in sets]
    return [dict(zip(keys, c, strict=True)) for c in itertools.product(*(v for _, v in sets))]


def _per_joint(key: str, value: Any, scenario: Scenario) -> Any:
    """A single number for a per-joint field goes to every joint."""
    if key in _PAIRS and isinstance(value, int | float) and not isinstance(value, bool):
        return [value] * scenario.robot.nv
    return value


# --- one run ---------------------------------------------------------------------------------


def _est_columns(row: dict[str, Any], name: str, est: MassEstimate, m_true: float) -> None:
    ok = est.identifiable and math.isfinite(est.kg)
    row[f"{name}_kg"] = est.kg if ok else math.nan
    row[f"{name}_std_kg"] = est.std_kg
    row[f"{name}_identifiable"] = bool(est.identifiable)
    row[f"{name}_error_g"] = (est.kg - m_true) * 1000.0 if ok else math.nan


def run_one(
    scenario: Scenario,
    seed: int,
    overrides: Mapping[str, Any] | None = None,
    *,
    gradient: bool = False,
    static: bool = True,
) -> dict[str, Any]:
    """One Monte Carlo run → one row (plain str/float/int/bool values): the scenario with
    ``sensors.seed`` = ``seed`` and the dotted-key ``overrides`` (recorded in the row), the
    gradient-only baseline with ``gradient`` (a second simulation), static weighing with
    ``static`` (cheap; the paper's structure). A run that fails (diverges, bad value) gives a
    row with ``status`` = the error message and NaN estimates, so one bad grid point does not
    stop a sweep."""
    overrides = dict(overrides or {})
    row: dict[str, Any] = {column_name(k): _cell(v) for k, v in overrides.items()}
    row["seed"] = int(seed)
    start = time.perf_counter()
    try:
        fixed = {k: _per_joint(k, v, scenario) for k, v in overrides.items()}
        sc = apply_overrides(scenario, {**fixed, "sensors.seed": int(seed)})
        _run_columns(row, sc, gradient, static)
        row["status"] = "ok"
    except (RassorError, ValueError, np.linalg.LinAlgError) as exc:
        row["status"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")
    row["wall_s"] = time.perf_counter() - start
    return row


def _run_columns(row: dict[str, Any], sc: Scenario, gradient: bool, static: bool) -> None:
    """The run's estimates into the row."""
    truth = sc.masses_true_final()
    links = list(truth)
    m_true = truth[links[0]] if links else math.nan
    row["m_reg_true_kg"] = m_true
    res = run_scenario(sc)
    stack = rebuild_stack(res, offsets=True, drift=True)
    model = PayloadModel(Regressor(res.robot, res.param))
    for name, est in estimate_all(res.theta_hat[-1], model, stack=stack).items():
        _est_columns(row, name, est, m_true)
        if name == DEFAULT_ESTIMATOR:
            for k, v in est.details.items():
                if k.startswith("tau_offset"):
                    row[f"{name}_{k}"] = float(v)
    if len(links) > 1:
        for link, est in physical_masses(model, stack).items():
            row[f"m_{link}_true_kg"] = truth[link]
            _est_columns(row, f"{DEFAULT_ESTIMATOR}@{link}", est, truth[link])
    if static and sc.robot.paper is not None:
        w = static_weighing(sc.robot, sc.sensors, gap_s=sc.run.duration)
        _est_columns(row, "static", w.estimate, m_true)
    if gradient:
        _gradient_columns(row, sc, m_true)
    row["stack_points"] = int(res.stack_points)
    for j, peak in enumerate(np.abs(res.tau_cmd).max(axis=0)):
        row[f"tau_peak{j + 1}_Nm"] = float(peak)


def _gradient_columns(row: dict[str, Any], sc: Scenario, m_true: float) -> None:
    """The gradient-only baseline's columns; its own failure (it may diverge where the ICL
    loop does not) goes to ``gradient_status`` and leaves the run's ``status`` alone."""
    try:
        gr = gradient_only(sc.robot, sc.trajectory, sc.gains, **sc.simulate_kwargs())
        _est_columns(row, "gradient", gr.estimate, m_true)
        row["gradient_status"] = "ok"
    except (RassorError, ValueError, np.linalg.LinAlgError) as exc:
        _est_columns(row, "gradient", MassEstimate("gradient", math.nan, math.nan, False), m_true)
        row["gradient_status"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")


def _cell(v: Any) -> Any:
    return json.dumps(list(v)) if isinstance(v, list | tuple) else v


@dataclass(frozen=True)
class SweepTask:
    """One grid point × seed, picklable (for process pools and Dask): the base scenario as its
    TOML mapping and file, parsed again in the worker."""

    data: dict[str, Any]
    source: Path | None
    seed: int
    overrides: dict[str, Any] = field(default_factory=dict)
    gradient: bool = False


def run_task(task: SweepTask) -> dict[str, Any]:
    """:func:`run_one` on a :class:`SweepTask` (the function the workers call)."""
    try:
        scenario = parse_scenario(task.data, task.source)
        return run_one(scenario, task.seed, task.overrides, gradient=task.gradient)
    except Exception as exc:  # a worker must always hand back a row
        row = {column_name(k): _cell(v) for k, v in task.overrides.items()}
        row["seed"] = task.seed
        row["status"] = f"{type(exc).__name__}: {exc} | {traceback.format_exc(limit=2)}"
        return row


def make_tasks(
    scenario: Scenario | None,
    sets: Sequence[tuple[str, Sequence[Any]]],
    seeds: Iterable[int],
    *,
    gradient: bool = False,
) -> list[SweepTask]:
    """Every (grid point, seed) of a sweep, the grid checked up front."""
    base = scenario or default_scenario()
    grid = expand_grid(sets)
    for point in grid:  # raises ScenarioError now rather than in a worker
        check_cost(apply_overrides(base, {k: _per_joint(k, v, base) for k, v in point.items()}))
    data = base.to_dict()
    return [SweepTask(data, base.source, int(s), dict(p), gradient) for p in grid for s in seeds]


def run_sweep(
    tasks: Sequence[SweepTask],
    *,
    jobs: int | None = None,
    dask: str | None = None,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every task (from :func:`make_tasks`) in parallel; rows come back in task order.

    ``jobs`` worker processes (default: the machine's cores; ``1``: in this process), or with
    ``dask`` a Dask ``"local"`` LocalCluster of ``jobs`` workers or a scheduler address
    (``tcp://host:8786``; ImportError without dask.distributed); a tqdm bar on stderr with
    ``progress``; ``on_row`` called with each row as it arrives.
    """
    from tqdm.auto import tqdm

    jobs = jobs or os.cpu_count() or 1
    rows: list[dict[str, Any] | None] = [None] * len(tasks)
    bar = tqdm(total=len(tasks), desc="sweep", unit="run", disable=not progress)

    def done(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        bar.update(1)
        if on_row is not None:
            on_row(row)

    try:
        if dask is not None:
            _run_dask(tasks, dask, jobs, done)
        elif jobs <= 1:
            for i, t in enumerate(tasks):
                done(i, run_task(t))
        else:
            ex, finished = ProcessPoolExecutor(max_workers=jobs), False
            try:  # on an interrupt the queued runs are dropped, not waited for
                futures = {ex.submit(run_task, t): i for i, t in enumerate(tasks)}
                for fut in as_completed(futures):
                    done(futures[fut], fut.result())
                finished = True
            finally:
                ex.shutdown(wait=finished, cancel_futures=True)
    finally:
        bar.close()
    return [r for r in rows if r is not None]


def _run_dask(
    tasks: Sequence[SweepTask], address: str, jobs: int, done: Callable[[int, dict[str, Any]], None]
) -> None:
    try:
        from dask.distributed import Client, LocalCluster
        from dask.distributed import as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - exercised without the extra
        raise ImportError("--dask needs dask.distributed: pip install 'rassor-pin[dask]'") from exc
    local = address == "local"
    cluster = (
        LocalCluster(n_workers=jobs, threads_per_worker=1, dashboard_address=None)
        if local
        else None
    )
    client = Client(cluster if local else address)
    try:
        futures = client.map(run_task, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            done(index[fut.key], fut.result())
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# --- output ----------------------------------------------------------------------------------


def columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """All columns of the rows, in first-seen order."""
    return list(dict.fromkeys(k for r in rows for k in r))


def write_csv(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Write the rows (one per run) to a CSV file; NaN → empty cell."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = columns(rows)
    with p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            cells = ((c, r.get(c, "")) for c in cols)
            w.writerow(
                {k: "" if isinstance(v, float) and not math.isfinite(v) else v for k, v in cells}
            )
    return p


def error_names(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Estimator and baseline names that have an ``_error_g`` column."""
    return [c[: -len("_error_g")] for c in columns(rows) if c.endswith("_error_g")]


def sweep_settings(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[tuple[Any, ...]]]:
    """The swept-field columns whose values differ between rows, and each row's setting."""
    cols = [c for c in columns(rows) if "." in c]
    cols = [c for c in cols if len({repr(r.get(c)) for r in rows}) > 1]
    return cols, [tuple(r.get(c) for c in cols) for r in rows]


def setting_label(cols: Sequence[str], values: Sequence[Any]) -> str:
    """``"tau_noise_std = 0.01 Nm, regolith_mass = 3 kg"`` for one grid setting."""
    units = {column_name(k): (k, u) for k, u in FIELD_UNITS.items()}
    parts = []
    for c, v in zip(cols, values, strict=True):
        key, unit = units.get(c, (c, ""))
        unit = unit.replace("_", "/").replace("Nm", "N·m").replace("m/s2", "m/s²")
        parts.append(f"{key.split('.')[-1]} = {v} {unit}".rstrip())
    return ", ".join(parts) or "all runs"


def plot_errors(
    rows: Sequence[Mapping[str, Any]], path: str | Path, *, title: str | None = None
) -> Path:
    """Final mass error [g] per estimator, one box + points per grid setting (colour, legend
    outside the axes); symlog axis whose limits hold every point."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = error_names(rows)
    cols, setting = sweep_settings(rows)
    groups = list(dict.fromkeys(setting))
    fig, ax = plt.subplots(figsize=(max(7.0, 1.3 * len(names) + 4), 5.0), constrained_layout=True)
    width = 0.8 / max(len(groups), 1)
    rng = np.random.default_rng(0)
    every: list[float] = []
    for g, values in enumerate(groups):
        members = [r for r, s in zip(rows, setting, strict=True) if s == values]
        for i, n in enumerate(names):
            d = np.array([float(r.get(f"{n}_error_g", math.nan)) for r in members])
            d = d[np.isfinite(d)]
            x = i + 1 + (g - (len(groups) - 1) / 2) * width
            if not d.size:
                ax.text(x, 0, "n/a", ha="center", va="center", color="grey", fontsize=7)
                continue
            every.extend(d.tolist())
            color = f"C{g}"
            props: dict[str, Any] = {
                f"{p}props": {"color": color} for p in ("box", "whisker", "cap")
            }
            ax.boxplot([d], positions=[x], widths=0.8 * width, showfliers=False,
                       medianprops={"color": "k"}, **props)  # fmt: skip
            jitter = rng.uniform(-0.25, 0.25, d.size) * width
            label = setting_label(cols, values) if i == 0 else None
            ax.plot(x + jitter, d, "o", ms=3, alpha=0.7, color=color, label=label)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_yscale("symlog", linthresh=1.0)
    if every:
        top = 2.0 * max(1.0, float(np.max(np.abs(every))))
        ax.set_ylim(-top if min(every) < 0 else -1.0, top)
    for i in range(1, len(names)):
        ax.axvline(i + 0.5, color="0.85", lw=0.8)
    ax.set_xticks(np.arange(1, len(names) + 1), names, rotation=30, ha="right")
    ax.set_xlim(0.5, len(names) + 0.5)
    ax.set_ylabel("final m̂_reg − m_reg [g]")
    n_ok = sum(1 for r in rows if r.get("status") == "ok")
    ax.set_title(
        title or f"regolith-mass error per estimator ({n_ok} runs; symlog, linear within ±1 g)"
    )
    ax.grid(True, axis="y", alpha=0.3)
    if cols:
        ax.legend(title="grid setting", loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p
