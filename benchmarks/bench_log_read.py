"""Time and memory of reading a large log (default: 5 million rows of a 3-joint robot).

A synthetic log (smooth joint motions with seeded noise, rates logged unless --no-rates) is
written with :func:`rassor_pin.io.log_writing.write_log_arrays` into a temporary folder (one
block of rows at a time, so the writer's memory stays small), then read by
:func:`rassor_pin.io.log_reading.read_log` in a child process, so that the child's peak
resident set size (``ru_maxrss``) measures the reading alone. Printed: rows/s, MB/s, the
child's peak RSS above its RSS after the imports, and the size of the arrays read (t, q, q̇, τ)
it is bounded by. ``--tracemalloc`` also reports the peak of Python/numpy allocations (it
slows numpy down several times). Not a test.

    python benchmarks/bench_log_read.py [--rows 5000000] [--joints 3] [--no-rates] [--gzip]
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE_HZ = 1000.0
"""Sampling rate of the synthetic log [Hz]."""
DIGITS = 10
"""Significant digits written (a 3-joint row with rates is then about 110 bytes)."""
NOISE_RAD = 1e-6
"""Standard deviation of the noise on q [rad] (a 22-bit encoder's quantum)."""
WRITE_ROWS = 500_000
"""Rows synthesized and appended per block."""
SEED = 20240501


def synthesize(k0: int, n: int, joints: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """Rows k0 … k0 + n − 1: t, q, q̇, τ of sinusoids at a different frequency per joint."""
    t = (k0 + np.arange(n)) / RATE_HZ
    w = 0.5 + 0.3 * np.arange(joints)
    q = 0.4 * np.sin(np.outer(t, w)) + rng.normal(0.0, NOISE_RAD, (n, joints))
    dq = 0.4 * w * np.cos(np.outer(t, w))
    tau = 50.0 + 20.0 * np.cos(np.outer(t, 1.7 * w))
    return t, q, dq, tau


def write(path: Path, rows: int, joints: int, rates: bool) -> float:
    """Write the log block by block (each block through write_log_arrays, appended)."""
    from rassor_pin.io.log_writing import write_log_arrays

    rng = np.random.default_rng(SEED)
    start = time.perf_counter()
    part = path.with_name("part.csv")
    with open(path, "wb") as out:
        for k0 in range(0, rows, WRITE_ROWS):
            t, q, dq, tau = synthesize(k0, min(WRITE_ROWS, rows - k0), joints, rng)
            write_log_arrays(part, t, q, tau, dq if rates else None, digits=DIGITS)
            text = part.read_bytes()
            out.write(text if k0 == 0 else text[text.index(b"\n") + 1 :])
    part.unlink()
    return time.perf_counter() - start


def _rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def read_child(path: str, joints: int, use_tracemalloc: bool) -> None:
    """In the child process: read the log, print one JSON line of figures."""
    for module in ("scipy.ndimage", "scipy.signal"):  # read_log's: loaded before the baseline
        importlib.import_module(module)

    from rassor_pin.io.log_reading import read_log

    base_kb = _rss_kb()
    if use_tracemalloc:
        import tracemalloc

        tracemalloc.start()
    start, cpu0 = time.perf_counter(), time.process_time()
    log = read_log(path, n_joints=joints)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu0
    traced = 0
    if use_tracemalloc:
        import tracemalloc

        traced = tracemalloc.get_traced_memory()[1]
    arrays = sum(a.nbytes for a in (log.t, log.q, log.dq, log.tau))
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    figures = {
        "rows": log.rows_read,
        "samples": log.n_samples,
        "segments": len(log.segments),
        "velocity_source": log.velocity_source,
        "wall_s": wall,
        "cpu_s": cpu,
        "rss_after_imports_mb": base_kb / 1024,
        "peak_rss_mb": peak_kb / 1024,
        "arrays_mb": arrays / 2**20,
        "traced_peak_mb": traced / 2**20,
        "warnings": list(log.warnings),
    }
    print(json.dumps(figures))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", type=int, default=5_000_000)
    p.add_argument("--joints", type=int, default=3)
    p.add_argument("--no-rates", action="store_true", help="leave the rate columns out")
    p.add_argument("--gzip", action="store_true", help="read a gzip-compressed copy")
    p.add_argument("--tracemalloc", action="store_true", help="also trace allocations")
    p.add_argument("--child", metavar="FILE", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        read_child(args.child, args.joints, args.tracemalloc)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.csv"
        wrote = write(path, args.rows, args.joints, not args.no_rates)
        if args.gzip:
            subprocess.run(["gzip", "-6", str(path)], check=True)
            path = path.with_name("log.csv.gz")
        size = path.stat().st_size
        cmd = [sys.executable, __file__, "--child", str(path), "--joints", str(args.joints)]
        out = subprocess.run(
            cmd + (["--tracemalloc"] if args.tracemalloc else []),
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        f = json.loads(out.strip().splitlines()[-1])
    print(f"{platform.processor() or platform.machine()}, Python {platform.python_version()}")
    print(
        f"log: {args.rows} rows × {args.joints} joints, rates "
        f"{'no' if args.no_rates else 'yes'}, {size / 1e6:.0f} MB"
        f"{' (gzip)' if args.gzip else ''}; written in {wrote:.1f} s"
    )
    print(
        f"read_log: {f['wall_s']:.1f} s = {f['rows'] / f['wall_s']:,.0f} rows/s = "
        f"{size / 1e6 / f['wall_s']:.1f} MB/s; CPU {f['cpu_s']:.1f} s = "
        f"{f['rows'] / f['cpu_s']:,.0f} rows/CPU-s (q̇ {f['velocity_source']}, "
        f"{f['segments']} segment(s), {f['samples']} samples)"
    )
    extra = f["peak_rss_mb"] - f["rss_after_imports_mb"]
    print(
        f"memory: peak RSS {f['peak_rss_mb']:.0f} MB, {extra:.0f} MB above the "
        f"{f['rss_after_imports_mb']:.0f} MB after imports = {extra / f['arrays_mb']:.2f} × the "
        f"{f['arrays_mb']:.0f} MB of arrays read"
        + (f"; tracemalloc peak {f['traced_peak_mb']:.0f} MB" if args.tracemalloc else "")
    )
    for w in f["warnings"]:
        print(f"warning: {w}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
