"""The vectorized twins of the ICL core's streaming forms (:mod:`rassor_pin.control.icl`), for
recorded data: the Coulomb sign across a period, the integral windows of a whole log, their
reversal counts. Each is tested equal to its streaming form."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..params import COULOMB_COLUMNS

__all__ = [
    "coulomb_integrals",
    "mask_reversals",
    "sign_changes",
    "window_batch",
    "window_reversals",
]


def sign_changes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where sgn(a) ≠ sgn(b), elementwise: a velocity reversal, start or stop inside the
    period from a to b (sgn(0) = 0). Vectorized twin of the window kernel's test; no
    product, so no underflow for tiny rates."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return ((a > 0.0) != (b > 0.0)) | ((a < 0.0) != (b < 0.0))


def coulomb_integrals(a: np.ndarray, b: np.ndarray, h: float) -> np.ndarray:
    """∫ sgn(v) over a period h for v linear from a to b, elementwise (exact). Vectorized twin
    of the window kernel's (``_icl_kernels.window_push``)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = h * np.sign(a)
    sw = sign_changes(a, b)
    if np.any(sw):
        aa, bb = a[sw], b[sw]
        fr = np.abs(aa) / (np.abs(aa) + np.abs(bb))
        out[sw] = h * (fr * np.sign(aa) + (1.0 - fr) * np.sign(bb))
    return out


def window_batch(
    momentum: np.ndarray,
    Y4: np.ndarray,
    dq: np.ndarray,
    tau_interval: np.ndarray,
    n: int,
    h: float,
    first: int | None = None,
    coulomb_columns: Sequence[int] = COULOMB_COLUMNS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorized :class:`IntegralWindow`: (𝒴, 𝒯, reversals) of every window of a log.

    The same arithmetic as :meth:`IntegralWindow.push` (trapezoidal ∫Y4, the Coulomb columns
    by :func:`coulomb_integrals`, ∫τ = h Σ τ under a zero-order hold), for recorded data.

    Args:
        momentum: M(q_k) q̇_k regressors, shape (N, n_joints, n_params).
        Y4: Y4(q_k, q̇_k), same shape.
        dq: q̇_k [rad/s], shape (N, n_joints).
        tau_interval: Torque applied over [t_j, t_{j+1}] [N·m], shape (N − 1, n_joints).
        n: Periods per window (:func:`window_samples`).
        h: Sample period [s].
        first: First sample whose window is returned (default n + 1, the first t > Δt of
            eq. 19; must be >= n).
        coulomb_columns: Column of each joint's Coulomb term (``-1``: none).

    Returns:
        𝒴 (m, n_joints, n_params), 𝒯 (m, n_joints) [N·m·s] and, per joint, the number of
        periods with a velocity sign change in each window (m, n_joints), for the windows
        ending at samples first … N − 1.
    """
    first = n + 1 if first is None else first
    if first < n:
        raise ValueError(f"first = {first} must be >= the window's {n} periods")
    dq = np.asarray(dq, dtype=float)
    inc = 0.5 * h * (Y4[:-1] + Y4[1:])  # period j → j + 1, stored at j
    a, c = dq[:-1], dq[1:]
    crossed = sign_changes(a, c)
    for r, col in enumerate(coulomb_columns):
        if col >= 0:
            sw = crossed[:, r]
            inc[sw, r, col] = coulomb_integrals(a[sw, r], c[sw, r], h)
    dT = h * np.asarray(tau_interval, dtype=float)
    ks = np.arange(first, momentum.shape[0])
    calY = momentum[ks] - momentum[ks - n] + _window_sums(inc, ks, n)
    calT = _window_sums(dT, ks, n)
    return calY, calT, _window_sums(crossed.astype(np.int64), ks, n)


def _window_sums(per_period: np.ndarray, ks: np.ndarray, n: int) -> np.ndarray:
    """Σ of the per-period values (period j: t_j → t_{j+1}, at index j) over the n periods
    of each window ending at sample k ∈ ks."""
    c = np.concatenate([np.zeros((1, *per_period.shape[1:]), per_period.dtype), per_period])
    np.cumsum(c, axis=0, out=c)
    return c[ks] - c[ks - n]


def window_reversals(dq: np.ndarray, n: int, first: int | None = None) -> np.ndarray:
    """Per joint, the periods with a velocity sign change (:func:`sign_changes`) inside each
    window ending at samples first … N − 1 (default first = n + 1, as :func:`window_batch`);
    shape (m, n_joints)."""
    first = n + 1 if first is None else first
    dq = np.asarray(dq, dtype=float)
    crossed = sign_changes(dq[:-1], dq[1:]).astype(np.int64)
    return _window_sums(crossed, np.arange(first, dq.shape[0]), n)


def mask_reversals(
    calY: np.ndarray, calT: np.ndarray, reversals: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Zero the rows of joints that reversed inside their window (what the stack does under
    ``skip_reversals``).

    Args:
        calY: 𝒴, shape (m, n_joints, n_params).
        calT: 𝒯, shape (m, n_joints).
        reversals: Per-joint reversal counts from :func:`window_batch`, shape (m, n_joints).

    Returns:
        (𝒴, 𝒯, rows, keep): copies with those rows zeroed; ``rows`` (m, n_joints) is True for
        the rows kept, ``keep`` (m,) for the windows with at least one row left.
    """
    rows = np.asarray(reversals) == 0
    return calY * rows[:, :, None], calT * rows, rows, rows.any(axis=1)
