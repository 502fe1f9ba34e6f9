"""Writing logs in the format of :mod:`~rassor_pin.io.log_format`, atomically.

A log is written under a temporary name in the target's folder and renamed onto the target
(``os.replace``) when complete, so a failure or Ctrl-C never leaves a truncated log. A name
ending in ``.gz`` is written gzip-compressed.
"""

from __future__ import annotations

import contextlib
import gzip
import io
import os
import secrets
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .log_format import EXCAVATING_COLUMN, EXCAVATING_PREFIX, LogColumns

__all__ = ["GZIP_LEVEL", "atomic_binary", "write_log", "write_log_arrays"]

GZIP_LEVEL = 6
"""zlib compression level of a ``.gz`` log (9 is 3 × slower for 3 % smaller logs)."""
ROWS_PER_WRITE = 20000
"""Rows formatted at a time."""


@contextlib.contextmanager
def atomic_binary(path: Path) -> Iterator[io.BufferedIOBase]:
    """A binary file written under a temporary name in ``path``'s folder and renamed onto
    ``path`` when the block ends without an exception (removed otherwise). The file gets the
    permissions of a newly created file (the umask's)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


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
    """Write arrays as a log (format: :mod:`~rassor_pin.io.log_format`).

    Args:
        path: The file to write (replaced if it exists; its folder is created); gzip when
            the name ends in ``.gz``.
        t: Sample times [s], shape (n,).
        q: Joint coordinates [rad or m], shape (n, N).
        tau: Torques [N·m] (forces [N]) applied over [t_k, t_{k+1}), shape (n, N).
        dq: Joint rates [rad/s or m/s], shape (n, N), or ``None`` to leave them out.
        joint_units: ``"rad"`` or ``"m"`` per joint (the column names; default all rad).
        excavating: Optional 0/1 flags: shape (n,) or (n, 1) for one ``excavating`` column,
            (n, P) for one ``excavating_<link>`` column per payload link.
        payload_links: The P links' names (needed when P > 1).
        digits: Significant digits (17 round-trips doubles exactly).

    Returns:
        The path written.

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
    with atomic_binary(path) as raw:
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


def _write_text(
    raw: io.BufferedIOBase, compress: bool, header: str, data: np.ndarray, digits: int
) -> None:
    """The header and the rows as ``%.{digits}g`` cells (ROWS_PER_WRITE at a time), gzip if
    ``compress`` (reproducibly: no name or time in the gzip header)."""
    stream: io.BufferedIOBase = (
        gzip.GzipFile(filename="", fileobj=raw, mode="wb", compresslevel=GZIP_LEVEL, mtime=0)
        if compress
        else raw
    )
    stream.write((header + "\n").encode("utf-8"))
    row = ",".join([f"%.{digits}g"] * data.shape[1]) + "\n"
    for a in range(0, data.shape[0], ROWS_PER_WRITE):
        block = data[a : a + ROWS_PER_WRITE]
        stream.write(((row * block.shape[0]) % tuple(block.ravel().tolist())).encode("ascii"))
    if compress:
        stream.close()  # the gzip trailer; raw stays open


def write_log(result: Any, path: str | Path, *, velocity: bool = True, digits: int = 17) -> Path:
    """Write the measured signals of a simulation as a log.

    Row k holds t_k, the measured q(t_k) and q̇(t_k), and the torque measured over
    [t_k, t_{k+1}), which is ``result.tau_meas[k + 1]`` (``tau_meas[k]`` of a simulation is
    the torque measured over the *previous* period). The simulation's last sample has no
    measured torque after it, so the log has one row fewer than the result; replaying the
    log gives exactly the integral data (𝒴ᵢ, 𝒯ᵢ) that the simulated controller's ICL saw at
    samples 0 … n − 2.

    Args:
        result: An object with ``t`` (n,) and ``q_meas``, ``dq_meas``, ``tau_meas`` (n, N);
            optionally ``excavating`` (n, P) and ``robot`` (its ``joint_units`` name the
            columns, its ``payload_links`` the flag columns).
        path: The file to write (replaced if it exists; gzip if it ends in ``.gz``).
        velocity: Also write the measured rates (otherwise a reader estimates them from q).
        digits: Significant digits.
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
