"""Writing logs in the format of :mod:`~rassor_pin.io.log_format`, atomically
(:func:`~rassor_pin.io.jsonio.atomic_open`); a name ending in ``.gz`` is written gzip-compressed.
"""

from __future__ import annotations

import gzip
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from .jsonio import atomic_open
from .log_format import EXCAVATING_COLUMN, EXCAVATING_PREFIX, LogColumns

GZIP_LEVEL = 6
"""zlib compression level of a ``.gz`` log (9 is 3 × slower for 3 % smaller logs)."""
ROWS_PER_WRITE = 20000
"""Rows formatted at a time."""


def write_log_arrays(
    path: str | Path,
    t: np.ndarray,
    q: np.ndarray,
    tau: np.ndarray,
    dq: np.ndarray | None = None,
    *,
    joint_units: Sequence[str] | None = None,
    excavating: np.ndarray | None = None,
    payload_links: Sequence[str] = (),
    digits: int = 17,
) -> Path:
    """Write arrays as a log and return its path (replaced if it exists, its folder created;
    gzip when the name ends in ``.gz``): t (n,) [s], q, τ (applied over [t_k, t_{k+1})) and
    optionally q̇, (n, N) in SI units; ``joint_units`` ``"rad"``/``"m"`` per joint (default
    all rad); ``excavating`` 0/1, (n,) or (n, 1) for one ``excavating`` column, (n, P) for one
    column per ``payload_links``; ``digits`` significant (17 round-trips doubles).

    Raises:
        ValueError: arrays whose shapes disagree, or flags without their links' names.
    """
    path = Path(path)
    t = np.asarray(t, dtype=float).reshape(-1)
    q2 = _joints(q, t.size, "q")
    units = tuple(joint_units) if joint_units is not None else ("rad",) * q2.shape[1]
    cols = LogColumns.from_units(units)
    parts = [t[:, None], _joints(q2, t.size, "q", cols.n_joints)]
    if dq is not None:
        parts.append(_joints(dq, t.size, "dq", cols.n_joints))
    parts.append(_joints(tau, t.size, "tau", cols.n_joints))
    names = list(cols.columns(rates=dq is not None))
    if excavating is not None:
        flags, flag_names = _flag_columns(excavating, t.size, payload_links)
        parts.append(flags)
        names += flag_names
    with atomic_open(path, "wb", parents=True) as raw:
        _write_text(raw, path.name.endswith(".gz"), ",".join(names), np.hstack(parts), digits)
    return path


def _joints(x: Any, n: int, name: str, n_joints: int | None = None) -> np.ndarray:
    """An (n, N) array of one joint signal (a 1-D array is one joint)."""
    a = np.asarray(x, dtype=float)
    a = a.reshape(-1, 1) if a.ndim == 1 else a
    if a.ndim != 2 or a.shape[0] != n or (n_joints is not None and a.shape[1] != n_joints):
        want = f"({n}, {n_joints})" if n_joints is not None else f"({n}, N)"
        raise ValueError(f"{name} has shape {np.shape(x)}, expected {want} (t has {n} rows)")
    return a


def _flag_columns(
    excavating: Any, n: int, payload_links: Sequence[str]
) -> tuple[np.ndarray, list[str]]:
    """The flag columns as 0/1 and their names."""
    f = np.asarray(excavating)
    f = f.reshape(-1, 1) if f.ndim == 1 else f
    if f.ndim != 2 or f.shape[0] != n:
        raise ValueError(f"excavating has shape {np.shape(excavating)}, expected ({n}, P)")
    if f.shape[1] == 1:
        return f.astype(bool).astype(float), [EXCAVATING_COLUMN]
    if len(payload_links) != f.shape[1]:
        raise ValueError(
            f"excavating has {f.shape[1]} columns but payload_links names "
            f"{len(payload_links)} links; give one name per column"
        )
    return f.astype(bool).astype(float), [EXCAVATING_PREFIX + link for link in payload_links]


def _write_text(raw: IO[bytes], compress: bool, header: str, data: np.ndarray, digits: int) -> None:
    """The header and the rows as ``%.{digits}g`` cells (ROWS_PER_WRITE at a time), gzip if
    ``compress`` (reproducibly: no name or time in the gzip header)."""
    stream: Any = raw
    if compress:
        stream = gzip.GzipFile("", "wb", GZIP_LEVEL, raw, mtime=0)
    stream.write((header + "\n").encode("utf-8"))
    row = ",".join([f"%.{digits}g"] * data.shape[1]) + "\n"
    for a in range(0, data.shape[0], ROWS_PER_WRITE):
        block = data[a : a + ROWS_PER_WRITE]
        stream.write(((row * block.shape[0]) % tuple(block.ravel().tolist())).encode("ascii"))
    if compress:
        stream.close()  # the gzip trailer; raw stays open


def write_log(result: Any, path: str | Path, *, velocity: bool = True, digits: int = 17) -> Path:
    """Write the measured signals of a simulation (``t``, ``q_meas``, ``dq_meas`` unless not
    ``velocity``, ``tau_meas``, optionally ``excavating`` and ``robot``'s joint units and
    payload links) as a log, as :func:`write_log_arrays`.

    Row k holds t_k, q(t_k), q̇(t_k) and the torque measured over [t_k, t_{k+1}), which is
    ``tau_meas[k + 1]`` (``tau_meas[k]`` is over the previous period), so the log has one row
    fewer than the result; replaying it gives exactly the integral data (𝒴ᵢ, 𝒯ᵢ) that the
    simulated controller's ICL saw at samples 0 … n − 2.
    """
    n = len(result.t)
    if n < 2:
        raise ValueError("the simulation has fewer than two samples")
    robot = getattr(result, "robot", None)
    units = getattr(robot, "joint_units", None)
    links = tuple(getattr(robot, "payload_links", ()) or ())
    flags = getattr(result, "excavating", None)
    return write_log_arrays(
        path,
        np.asarray(result.t)[: n - 1],
        np.asarray(result.q_meas)[: n - 1],
        np.asarray(result.tau_meas)[1:n],
        np.asarray(result.dq_meas)[: n - 1] if velocity else None,
        joint_units=None if units is None else tuple(units),
        excavating=None if flags is None else np.asarray(flags)[: n - 1],
        payload_links=links,
        digits=digits,
    )
