"""Payload masses of any URDF from a logged run (N joints), offline.

The log: a UTF-8 CSV file, one header line, one row per sample, columns in any order (others
ignored; ``#`` lines skipped):

=================  ========  ======================================================
``t_s``            s         sample time, strictly increasing, uniform period
``q{i}_rad``       rad (m)   joint i = 1 … N in Pinocchio's joint order
``dq{i}_rad_s``    rad/s     optional (all N or none): q̇_i at t_k
``tau{i}_Nm``      N·m (N)   torque applied from t_k to t_{k+1} (zero-order hold)
=================  ========  ======================================================

Without rate columns q̇ is the Savitzky–Golay derivative of q (``scipy.signal.savgol_filter``,
window :data:`SG_WINDOW_S`, order 3). The estimate is the ICL's, offline: every integral
window of Δt (:func:`rassor_pin.control.icl.window_batch` on the general regressors), the rows
of joints that reversed inside their window left out (Coulomb friction is set-valued there),
the normal equations summed, then :func:`~rassor_pin.estimation.payloads.fit_payloads` for
the named payload links (mass, σ, identifiable).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..control.icl import mask_reversals, window_batch, window_samples
from ..dynamics.base_params import BaseParameters, UrdfRobot, base_parameters
from ..dynamics.general import GeneralRegressor
from ..exceptions import LogError
from .payloads import BaseStack, PayloadFit, PayloadModel, fit_payloads

__all__ = ["GeneralLog", "estimate_general_log", "read_general_log", "write_general_log"]

PERIOD_RTOL = 1e-6
"""Largest relative deviation of a sample period from the median."""
SG_WINDOW_S = 0.05
"""Savitzky–Golay window for q̇ from q [s] (at least 5 samples)."""


@dataclass(frozen=True, eq=False)
class GeneralLog:
    """A log of N joints: t (n,), q, dq, tau (n, N), the period h [s], notes."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    h: float
    rates_logged: bool
    path: Path | None


def _columns(
    header: list[str], n: int, path: Path
) -> tuple[list[int], list[int] | None, list[int]]:
    idx = {name.strip(): i for i, name in enumerate(header)}
    missing = [c for c in ["t_s", *(f"q{i}_rad" for i in range(1, n + 1)),
                           *(f"tau{i}_Nm" for i in range(1, n + 1))] if c not in idx]  # fmt: skip
    if missing:
        raise LogError(
            f"missing columns {missing} for a {n}-joint robot (header {header}); name them "
            "t_s, q1_rad … qN_rad, tau1_Nm … tauN_Nm (dq1_rad_s … optional)",
            path,
            missing[0],
        )
    rates = [f"dq{i}_rad_s" for i in range(1, n + 1)]
    have = [r in idx for r in rates]
    if any(have) and not all(have):
        raise LogError(
            f"give all rate columns {rates} or none (found {[r for r in rates if r in idx]})",
            path,
            rates[have.index(False)],
        )
    q = [idx["t_s"], *(idx[f"q{i}_rad"] for i in range(1, n + 1))]
    tau = [idx[f"tau{i}_Nm"] for i in range(1, n + 1)]
    return q, ([idx[r] for r in rates] if all(have) else None), tau


def _cells(rows: list[list[str]], p: Path) -> np.ndarray:
    """The data rows as floats; a LogError names the row and column of a bad cell."""
    header = rows[0]
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=1):
        if len(row) != len(header):
            raise LogError(f"row {r} has {len(row)} fields, the header {len(header)}", p, None, r)
        for c, cell in enumerate(row):
            try:
                data[r - 1, c] = float(cell)
            except ValueError:
                raise LogError(
                    f"row {r}, column {header[c]!r}: {cell!r} is not a number",
                    p,
                    header[c],
                    r,
                    cell,
                ) from None
            if not math.isfinite(data[r - 1, c]):
                raise LogError(
                    f"row {r}, column {header[c]!r}: {cell!r} is not finite", p, header[c], r, cell
                )
    return data


def read_general_log(path: str | Path, n_joints: int) -> GeneralLog:
    """Read and check a log (module doc).

    Raises:
        LogError: unreadable file, missing columns, a non-numeric or non-finite cell (its
            row and column), time not increasing, a non-uniform period, too few rows.
    """
    p = Path(path)
    try:
        lines = [
            ln
            for ln in p.read_text(encoding="utf-8").splitlines()
            if ln.strip() and not ln.startswith("#")
        ]
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"cannot read the log ({exc})", p) from exc
    if len(lines) < 3:
        raise LogError("needs a header line and at least 2 data rows", p)
    rows = list(csv.reader(lines))
    header = rows[0]
    qcols, dqcols, taucols = _columns(header, n_joints, p)
    data = _cells(rows, p)
    t = data[:, qcols[0]]
    dt = np.diff(t)
    if np.any(dt <= 0):
        r = int(np.flatnonzero(dt <= 0)[0]) + 2
        raise LogError(
            f"t_s does not increase at row {r} ({t[r - 2]!r} → {t[r - 1]!r})", p, "t_s", r, t[r - 1]
        )
    h = float(np.median(dt))
    if np.any(np.abs(dt - h) > PERIOD_RTOL * h):
        r = int(np.flatnonzero(np.abs(dt - h) > PERIOD_RTOL * h)[0]) + 2
        raise LogError(
            f"the sample period is not uniform (row {r}: {dt[r - 2]!r} s vs the median {h!r} s); "
            "resample the log onto a uniform grid",
            p,
            "t_s",
            r,
            dt[r - 2],
        )
    q = data[:, qcols[1:]]
    if dqcols is not None:
        dq = data[:, dqcols]
    else:
        from scipy.signal import savgol_filter

        L = max(5, int(round(SG_WINDOW_S / h)) | 1)
        if q.shape[0] < L:
            raise LogError(f"{q.shape[0]} rows are too few to differentiate q (need {L})", p)
        dq = savgol_filter(q, L, 3, deriv=1, delta=h, axis=0)
    return GeneralLog(t, q, np.ascontiguousarray(dq), data[:, taucols], h, dqcols is not None, p)


def _stack(base: BaseParameters, log: GeneralLog, window: float) -> BaseStack:
    reg = GeneralRegressor(base)
    n, N, p = log.q.shape[0], base.robot.nv, base.n_base
    mom, Y4 = np.empty((n, N, p)), np.empty((n, N, p))
    for k in range(n):
        reg.momentum(log.q[k], log.dq[k], out=mom[k])
        reg.Y4(log.q[k], log.dq[k], out=Y4[k])
    m = window_samples(window, log.h)
    if n <= m + 1:
        raise LogError(f"{n} rows cover less than one window of {window} s; log longer", log.path)
    cols = [base.n_base_rigid + N + i for i in range(N)]
    calY, calT, rev = window_batch(mom, Y4, log.dq, log.tau[:-1], m, log.h, coulomb_columns=cols)
    calY, calT, _, keep = mask_reversals(calY, calT, rev)
    Yr, Tr = calY[keep].reshape(-1, p), calT[keep].reshape(-1)
    return BaseStack(Yr.T @ Yr, Yr.T @ Tr, int(keep.sum()), float(Tr @ Tr), int(Tr.size))


def estimate_general_log(
    path: str | Path,
    robot: UrdfRobot,
    payload_links: Sequence[str],
    *,
    window: float = 0.2,
    base: BaseParameters | None = None,
) -> tuple[PayloadFit, GeneralLog]:
    """The payload fit of a log (module doc)."""
    base = base or base_parameters(robot)
    model = PayloadModel(base, payload_links)
    log = read_general_log(path, robot.nv)
    return fit_payloads(model, _stack(base, log, window)), log


def write_general_log(
    path: str | Path, t: np.ndarray, q: np.ndarray, dq: np.ndarray | None, tau: np.ndarray
) -> Path:
    """Write a log in this format (``dq=None``: no rate columns)."""
    N = q.shape[1]
    cols = ["t_s", *(f"q{i}_rad" for i in range(1, N + 1))]
    blocks = [t[:, None], q]
    if dq is not None:
        cols += [f"dq{i}_rad_s" for i in range(1, N + 1)]
        blocks.append(dq)
    cols += [f"tau{i}_Nm" for i in range(1, N + 1)]
    blocks.append(tau)
    p = Path(path)
    np.savetxt(p, np.hstack(blocks), delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    return p
