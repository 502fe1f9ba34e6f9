"""Joint-rate estimates for estimation (not for control): smoothed, at a fixed lag.

A controller needs q̇ now and pays for it in noise; an estimator can wait. Both estimates
here are Savitzky–Golay fits (a polynomial of degree ``order`` least-squares fitted to the
2L + 1 samples around t, evaluated at t), so they have no phase error: the online
:class:`FixedLagSmoother` returns the state at t − L from the samples up to t, the offline
:func:`smooth_log` the state at every t of a recorded log from the samples on both sides
(the same kernel, shortened and off-centre at the ends of the log).

Where the rates enter the ICL data matters more than how they are smoothed: see
:func:`rassor_pin.estimation.restack.weighted_window_data`, which needs q̇ only for the
Coriolis term of the drum's row and the Coulomb sign, and integrates the terms linear in q̇
over the measured position increments (no differentiation). A smoothed q̇ removes the plant's
real high-frequency jitter along with the encoder's noise, so it is never used where the
momentum M(q) q̇ is needed.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "DEFAULT_LAG_S",
    "DEFAULT_ORDER",
    "FixedLagSmoother",
    "savgol_kernels",
    "smooth_log",
]

DEFAULT_LAG_S = 0.1
"""Half-length L of the smoothing window [s] (the online lag)."""
DEFAULT_ORDER = 3
"""Degree of the fitted polynomial."""


def savgol_kernels(half: int, order: int, h: float, at: int | None = None) -> np.ndarray:
    """FIR coefficients of a Savitzky–Golay fit over 2·half + 1 samples, shape (2, 2·half + 1):
    row 0 gives q, row 1 gives q̇ [1/s] at sample ``at`` of the window (default its centre).

    Raises:
        ValueError: fewer samples than coefficients, h <= 0.
    """
    m = 2 * half + 1
    if half < 1 or m <= order:
        raise ValueError(f"window of {m} samples must exceed the order {order} (half = {half})")
    if not (h > 0 and math.isfinite(h)):
        raise ValueError(f"sample period h = {h!r} s must be > 0")
    at = half if at is None else at
    x = (np.arange(m) - at) * h
    scale = max(half * h, h)
    V = np.vander(x / scale, order + 1, increasing=True)  # (m, order + 1)
    pinv = np.linalg.pinv(V)  # coefficients of the fit = pinv @ samples
    return np.vstack([pinv[0], pinv[1] / scale])


class FixedLagSmoother:
    """Smoothed (q, q̇) at t − L, sample by sample, from the measured angles up to t.

    ``push`` one sample per control period; once 2L + 1 samples are in, ``state_into``
    writes the Savitzky–Golay estimate of the state L samples back (no phase error, lag L).
    With a rate sensor (``dq_meas`` given), q̇ is its smoothed reading instead of the
    derivative of q. Nothing is allocated per sample.

    Args:
        h: Sample period [s].
        lag_s: L [s] (rounded to whole samples, at least ``order`` / 2 + 1).
        order: Polynomial degree.
        n_joints: Joints.
    """

    def __init__(
        self, h: float, lag_s: float = DEFAULT_LAG_S, order: int = DEFAULT_ORDER, n_joints: int = 2
    ) -> None:
        half = max(round(lag_s / h), order // 2 + 1)
        self.half = int(half)
        self.h = float(h)
        self._k = savgol_kernels(self.half, order, h)
        self._m = 2 * self.half + 1
        self._q = np.zeros((2 * self._m, n_joints))
        self._v = np.zeros((2 * self._m, n_joints))
        self._i = 0
        self._count = 0
        self._rate = False

    @property
    def lag(self) -> float:
        """L [s]: the returned state is that of this long ago."""
        return self.half * self.h

    @property
    def ready(self) -> bool:
        """Whether a full window is in (``state_into`` is valid)."""
        return self._count >= self._m

    def push(self, q_meas: np.ndarray, dq_meas: np.ndarray | None = None) -> None:
        """Add the sample of this period (``dq_meas``: a rate sensor's reading, or ``None``)."""
        i, m = self._i, self._m
        self._q[i] = q_meas
        self._q[i + m] = q_meas
        if dq_meas is not None:
            self._rate = True
            self._v[i] = dq_meas
            self._v[i + m] = dq_meas
        self._i = (i + 1) % m
        self._count += 1

    def state_into(self, q_out: np.ndarray, dq_out: np.ndarray) -> bool:
        """Write (q, q̇) at t − L into the given arrays; ``False`` (nothing written) until
        :attr:`ready`."""
        if not self.ready:
            return False
        i, m = self._i, self._m
        win = self._q[i : i + m]  # oldest first
        np.dot(self._k[0], win, out=q_out)
        if self._rate:
            np.dot(self._k[0], self._v[i : i + m], out=dq_out)
        else:
            np.dot(self._k[1], win, out=dq_out)
        return True


def smooth_log(
    t: np.ndarray,
    q: np.ndarray,
    *,
    lag_s: float = DEFAULT_LAG_S,
    order: int = DEFAULT_ORDER,
) -> tuple[np.ndarray, np.ndarray, str]:
    """Zero-phase smoothed (q, q̇) of a uniformly sampled log without rate columns.

    The Savitzky–Golay fit of :class:`FixedLagSmoother` over 2L + 1 samples centred on each
    sample (off-centre within the first and last L samples).

    Args:
        t: Sample times [s], shape (n,), uniform.
        q: Angles [rad], shape (n, n_joints).
        lag_s: Half-window L [s].
        order: Polynomial degree.

    Returns:
        (q_s, dq_s, name): smoothed angles and rates, and a one-line description.

    Raises:
        ValueError: non-uniform or too short a log.
    """
    from scipy.signal import savgol_filter

    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.ndim != 1 or q.shape[0] != t.size or t.size < 2:
        raise ValueError(f"t {t.shape} and q {q.shape} must be (n,) and (n, joints), n >= 2")
    dt = np.diff(t)
    h = float(np.median(dt))
    if not (h > 0) or np.max(np.abs(dt - h)) > 1e-6 * h + 1e-12:
        raise ValueError(f"the samples must be uniform (period {h!r} s)")
    half = max(round(lag_s / h), order // 2 + 1)
    m = min(2 * half + 1, t.size if t.size % 2 else t.size - 1)
    if m <= order:
        raise ValueError(f"{t.size} samples are too few for a degree-{order} fit")
    q_s = savgol_filter(q, m, order, axis=0, mode="interp")
    dq_s = savgol_filter(q, m, order, deriv=1, delta=h, axis=0, mode="interp")
    name = f"Savitzky–Golay, degree {order}, {m} samples ({m * h:.3g} s), zero phase"
    return q_s, dq_s, name
