"""Helpers of the visualization tests: saved-run folders, process checks, Chromium shots.

``write_run_dir`` writes what ``rassor-pin simulate --out DIR`` saves for ``view`` to replay
(``summary.json`` with "urdf", "gravity_m_s2", "q_offset_rad"; ``timeseries.csv`` with
``t_s, q1_rad, q2_rad, qd1_rad, qd2_rad, ..., theta_hat_<name>, m_reg_hat_kg``), so that the
viewer can be tested without the simulate command.
"""

from __future__ import annotations

import colorsys
import contextlib
import csv
import json
import math
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from rassor_pin.estimation.paper_estimators import eq17_series
from rassor_pin.params import THETA_NAMES
from rassor_pin.sim.simulation import SimulationResult

CHROMIUM = "/usr/bin/chromium"
ARM_ORANGE = (0.95, 0.45, 0.10)
DRUM_BLUE = (0.15, 0.35, 0.85)
TRUE_YELLOW = (1.0, 0.85, 0.0)
EST_MAGENTA = (0.85, 0.10, 0.75)


THETA_UNITS = ("kg_m2", "kg_m2", "kg_m2", "Nm", "Nm", "Nm_s_rad", "Nm_s_rad", "Nm", "Nm")


def write_run_dir(
    result: SimulationResult, directory: Path, every: int = 1, units: bool = False
) -> Path:
    """Save a run like ``rassor-pin simulate --out DIR`` (every ``every``-th sample); θ̂
    columns ``theta_hat_<name>``, or ``theta_hat_<name>_<unit>`` with ``units``."""
    directory.mkdir(parents=True, exist_ok=True)
    robot = result.robot
    summary = {
        "urdf": str(robot.urdf_path) if robot.urdf_path is not None else None,
        "gravity_m_s2": robot.gravity,
        "q_offset_rad": [float(v) for v in robot.q_offset],
        "duration_s": result.duration,
    }
    (directory / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    m_hat = eq17_series(result.theta_hat, robot.constants)
    header = ["t_s", "q1_rad", "q2_rad", "qd1_rad", "qd2_rad", "dq1_rad_s", "dq2_rad_s"]
    header += ["e1_rad", "e2_rad", "tau1_Nm", "tau2_Nm"]
    if units:
        header += [f"theta_hat_{n}_{u}" for n, u in zip(THETA_NAMES, THETA_UNITS, strict=True)]
    else:
        header += [f"theta_hat_{n}" for n in THETA_NAMES]
    header += ["m_reg_hat_kg"]

    def cell(v: float) -> str:
        return "" if not math.isfinite(v) else repr(float(v))

    with (directory / "timeseries.csv").open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        for k in range(0, result.t.size, every):
            row = [result.t[k], *result.q[k], *result.qd[k], *result.dq[k], *result.e[k]]
            row += [*result.tau[k], *result.theta_hat[k], m_hat[k]]
            w.writerow([cell(v) for v in row])
    return directory


def alive(pid: int) -> bool:
    """Whether a process exists and is not a zombie (Linux /proc)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError, PermissionError):
        return False
    state = stat.rsplit(")", 1)[1].split()[0]
    return state not in ("Z", "X")


def wait_dead(pid: int, timeout: float = 10.0) -> bool:
    """Wait until a process is gone; True if it is."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not alive(pid):
            return True
        time.sleep(0.05)
    return not alive(pid)


def _parent_pid(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat.rsplit(")", 1)[1].split()[1])


def meshcat_servers(ancestor: int | None = None) -> set[int]:
    """PIDs of the live meshcat server processes descending from ``ancestor`` (default: this
    process), so that servers of other programs on the machine do not count."""
    root = os.getpid() if ancestor is None else ancestor
    pids = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        if b"meshcat.servers.zmqserver" not in cmd or not alive(int(entry.name)):
            continue
        pid: int | None = int(entry.name)
        for _ in range(64):
            pid = _parent_pid(pid) if pid is not None else None
            if pid is None or pid <= 1:
                break
            if pid == root:
                pids.add(int(entry.name))
                break
    return pids


def chromium_available() -> bool:
    return Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)


def screenshot(url: str, out: Path, budget_ms: int = 2500, size: tuple[int, int] = (800, 600),
               extra: tuple[str, ...] = ()) -> Path:  # fmt: skip
    """Headless-Chromium screenshot of a page (software WebGL), killed on time-out."""
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    args = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        f"--screenshot={out}",
        f"--window-size={size[0]},{size[1]}",
        f"--virtual-time-budget={budget_ms}",
        *extra,
        url,
    ]
    proc = subprocess.Popen(
        args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        _, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # any helper left behind
        shutil.rmtree(profile, ignore_errors=True)
    if not out.is_file():
        raise RuntimeError(f"no screenshot from chromium (exit {proc.returncode}): {err[-2000:]!r}")
    return out


def colour_mask(
    png: Path, rgb: tuple[float, float, float], hue_tol_deg: float = 14.0
) -> np.ndarray:
    """Pixels of a PNG whose hue is within ``hue_tol_deg`` of ``rgb``'s and strongly
    coloured (shading changes brightness, not hue)."""
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0
    mx, mn = img.max(axis=2), img.min(axis=2)
    delta = mx - mn
    sat = np.where(mx > 0, delta / np.maximum(mx, 1e-9), 0.0)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    d = np.maximum(delta, 1e-9)
    hue = np.where(mx == r, ((g - b) / d) % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4))
    hue = hue * 60.0
    target = colorsys.rgb_to_hsv(*rgb)[0] * 360.0
    diff = np.abs((hue - target + 180.0) % 360.0 - 180.0)
    return (diff < hue_tol_deg) & (sat > 0.5) & (mx > 0.25)
