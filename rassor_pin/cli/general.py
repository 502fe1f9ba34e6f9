"""The general route's command-line entry points, for ``simulate``, ``excite`` and
``estimate`` when a scenario has ``[robot] payload_links`` or ``--payload-link`` is given.

Each ``*_result`` function returns the JSON-ready dict (with ``"payloads": {"<link>":
{"mass_true_kg", "mass_hat_kg", "mass_std_kg", "time_to_1pct_s", …}}``); each ``run_*``
prints it (``as_json``: exactly one JSON object on stdout; otherwise a short text) and returns
the exit status.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import OutputExistsError

__all__ = [
    "estimate_result",
    "excite_result",
    "is_general_scenario_file",
    "run_estimate",
    "run_excite",
    "run_simulate",
    "simulate_result",
]


def _f(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def is_general_scenario_file(path: str | Path) -> bool:
    """Whether a scenario file is for the general route (its ``[robot]`` has
    ``payload_links``); ``False`` for a file that cannot be read or parsed (the paper
    route's loader then reports the problem)."""
    import tomllib

    from ..sim.general_scenario import is_general_scenario

    if not Path(path).is_file():  # a folder, FIFO or device: the scenario loader names it
        return False
    try:
        return is_general_scenario(tomllib.loads(Path(path).read_text(encoding="utf-8-sig")))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return False


def simulate_result(scenario: str | Path) -> dict[str, Any]:
    """Simulate a general scenario; its figures as a JSON-ready dict."""
    from ..sim.general_scenario import load_general_scenario

    sc = load_general_scenario(scenario)
    res = sc.run()
    err = np.abs(res.qd - res.q)
    return {
        "scenario": str(scenario),
        "urdf": str(sc.urdf),
        "gravity_m_s2": sc.gravity,
        "joints": list(res.base.robot.joint_names),
        "payloads": res.payloads(),
        "excitation_time_s": res.excitation_time,
        "lambda_min_final": float(res.lambda_min[-1]) if res.lambda_min.size else 0.0,
        "stack_points": res.stack.points,
        "tracking_error_max_rad": [float(x) for x in err.max(axis=0)],
        "tau_max_Nm": [float(x) for x in np.abs(res.tau).max(axis=0)],
        "gains": res.gains.to_dict(),
        "duration_s": float(res.t[-1]),
        "rate_Hz": res.rate,
        "wall_s": res.wall_s,
    }


def _text_payloads(payloads: dict[str, dict[str, Any]]) -> list[str]:
    lines = []
    for link, p in payloads.items():
        hat, std = p.get("mass_hat_kg"), p.get("mass_std_kg")
        est = "not identifiable" if hat is None else f"{hat:.6f} ± {std or 0.0:.2g} kg"
        true = p.get("mass_true_kg")
        t1 = p.get("time_to_1pct_s")
        extra = "" if true is None else f" (true {true:.6g} kg; within 1 % from "
        extra += "" if true is None else ("never" if t1 is None else f"{t1:.3g} s") + ")"
        lines.append(f"  {link}: {est}{extra}")
    return lines


def _emit(result: dict[str, Any], as_json: bool, head: str) -> int:
    from .common import print_json

    if as_json:
        print_json(result)
    else:
        print("\n".join([head, "payloads:", *_text_payloads(result["payloads"])]))
    return 0


def run_simulate(scenario: str | Path, as_json: bool = False) -> int:
    """``rassor-pin simulate --scenario S.toml [--json]`` for a general scenario."""
    r = simulate_result(scenario)
    head = (
        f"simulated {r['duration_s']:g} s at {r['rate_Hz']:g} Hz ({r['wall_s']:.2f} s wall), "
        f"joints {r['joints']}; excitation at {r['excitation_time_s']} s"
    )
    return _emit(r, as_json, head)


def excite_result(
    urdf: str | Path,
    payload_links: Sequence[str],
    out: str | Path,
    *,
    gravity: float = 1.65,
    fast: bool = False,
    duration: float = 10.0,
    force: bool = False,
) -> dict[str, Any]:
    """Design an exciting trajectory and write a scenario that starts on it (at rest on
    q_d(0)).

    Raises:
        OutputExistsError: ``out`` exists and ``force`` is not set.
    """
    from ..design.general_excite import design_general
    from ..dynamics.base_params import base_parameters, load_urdf
    from ..io.results import atomic_open
    from ..sim.general_scenario import GeneralScenario

    out_p = Path(out)
    if out_p.exists() and not force:
        raise OutputExistsError("exists; choose another --out or pass --force", out_p)
    robot = load_urdf(urdf, gravity)
    base = base_parameters(robot)
    design = design_general(robot, payload_links, fast=fast, base=base)
    sc = GeneralScenario(
        urdf=Path(urdf).resolve(),
        gravity=gravity,
        payload_links=tuple(payload_links),
        trajectory=design.trajectory,
        duration=duration,
        source=out_p,
    )
    with atomic_open(out_p) as fh:
        fh.write(sc.to_toml())
    return {
        "scenario": str(out_p),
        "urdf": str(urdf),
        "joints": list(robot.joint_names),
        "payload_links": list(payload_links),
        "score_relative_std_per_Nm": {k: _f(v) for k, v in design.payload_std.items()},
        "peak_velocity_fraction": (design.peak_velocity / robot.velocity_limit).tolist(),
        "peak_effort_fraction": (design.peak_effort / robot.effort_limit).tolist(),
        "candidates": design.candidates,
    }


def run_excite(
    urdf: str | Path,
    payload_links: Sequence[str],
    out: str | Path,
    *,
    gravity: float = 1.65,
    fast: bool = False,
    as_json: bool = False,
    force: bool = False,
) -> int:
    """``rassor-pin excite --urdf F --payload-link NAME … --out S.toml [--fast]``."""
    from .common import print_json

    r = excite_result(urdf, payload_links, out, gravity=gravity, fast=fast, force=force)
    if as_json:
        print_json(r)
    else:
        print(
            f"wrote {r['scenario']} ({len(r['joints'])} joints, {r['candidates']} candidates); "
            f"peak velocity {np.round(r['peak_velocity_fraction'], 2).tolist()}, peak effort "
            f"{np.round(r['peak_effort_fraction'], 2).tolist()} of the limits"
        )
    return 0


def estimate_result(
    log: str | Path,
    urdf: str | Path,
    payload_links: Sequence[str],
    *,
    gravity: float = 1.65,
    window: float = 0.2,
) -> dict[str, Any]:
    """Payload masses from an N-joint log (``q{i}_rad``, optional ``dq{i}_rad_s``,
    ``tau{i}_Nm``)."""
    from ..dynamics.base_params import load_urdf
    from ..estimation.general_log import estimate_general_log

    robot = load_urdf(urdf, gravity)
    fit, lg = estimate_general_log(log, robot, payload_links, window=window)
    payloads = {}
    for link, est in fit.payloads.items():
        d = est.to_dict()
        d.update({"mass_true_kg": None, "time_to_1pct_s": None})
        payloads[link] = d
    return {
        "log": str(log),
        "urdf": str(urdf),
        "joints": list(robot.joint_names),
        "rows": int(lg.t.size),
        "period_s": lg.h,
        "rates": "logged" if lg.rates_logged else "Savitzky-Golay derivative of q",
        "payloads": payloads,
    }


def run_estimate(
    log: str | Path,
    urdf: str | Path,
    payload_links: Sequence[str],
    *,
    gravity: float = 1.65,
    as_json: bool = False,
) -> int:
    """``rassor-pin estimate LOG --urdf F --payload-link NAME …``."""
    r = estimate_result(log, urdf, payload_links, gravity=gravity)
    return _emit(r, as_json, f"{r['log']}: {r['rows']} rows at {r['period_s']:g} s ({r['rates']})")
