"""Rebuild a run's history stack offline from what the controller measured, optionally with
nuisance columns for torque-sensor errors.

A constant torque-sensor offset β_j on joint j enters 𝒯 = ∫ τ_meas as β_j Δt, a drift d_j t
as d_j ∫ σ dσ: 𝒯ᵢ = 𝒴ᵢ θ + [Δt e_j] β + [∫σ dσ e_j] d. The controller's own stack holds only
S = Σ wᵢ 𝒴ᵢᵀ𝒴ᵢ and b = Σ wᵢ 𝒴ᵢᵀ𝒯ᵢ, which cannot be augmented afterwards (the cross sums
Σ wᵢ 𝒴ᵢ are missing), so :func:`rebuild_stack` replays the measured log (q_meas, q̇_meas,
τ_meas) with :func:`~rassor_pin.control.icl.window_batch` (the vectorized twin of the
controller's window) and the run's stack policy, and returns the augmented normal equations
as a :class:`~rassor_pin.control.icl.StackData`. Its θ block equals the controller's S, b (same
points, same weights; to rounding).

**Logs without a rate sensor** (an encoder's quantized angles, q̇ differentiated) are replayed
with a velocity-free formulation instead (:func:`weighted_window_data`): each window is
weighted by a Hann window w(σ) that vanishes at both ends and integrated by parts,

    ∫ w τ dσ = −∫ ẇ M(q) q̇ dσ + ∫ w Y4(q, q̇) dσ,

so there is no boundary momentum M(q) q̇ at the window's ends, and the terms linear in q̇
(−ẇ M(q) q̇ and F_v q̇) are Stieltjes sums Σ f(q̄_j) Δq_j over the measured position
increments: no differentiation, no errors in variables (a quantization error e of q enters
as −Σ Δf_j e_j, second order). Only the Coriolis terms (quadratic in q̇) and the Coulomb signs
need a rate: the zero-phase Savitzky–Golay rate of :mod:`rassor_pin.estimation.smoothing`. Its
error is the plant's real high-frequency jitter (the controller's k r feeds the
differentiated, quantized q̇ back into τ), which the smoother cannot see; its size is
estimated from the torque (the high-pass part of ∫ M(q)⁻¹ τ dσ with the URDF's M without the
payloads), and a joint's row is dropped from a window when the smoothed |q̇| comes within
:data:`DEADBAND_K` of that size of 0 anywhere in it (a dead band around the reversals, where
the plant's Coulomb sign flips with the jitter).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..control.icl import StackData, StackPolicy, is_excited, window_batch
from ..dynamics.regressor import Regressor
from ..model.robot import RobotModel
from . import crb, smoothing
from .payload_model import PayloadModel

__all__ = [
    "drift_columns",
    "efficient_stack",
    "is_quantized",
    "least_variance",
    "log_stack",
    "offset_columns",
    "rebuild_stack",
    "weighted_window_data",
    "window_data",
]

VELOCITY_MODES = ("auto", "measured", "integrated")
"""Rates in :func:`rebuild_stack`: the logged q̇ (``"measured"``), velocity-free
(``"integrated"``), the latter when q_meas is quantized or there is no q̇ (``"auto"``)."""
HANN_WINDOW_S = 0.4
"""Length of the Hann-weighted windows of the velocity-free formulation [s]."""
DEADBAND_K = 1.5
"""Dead band around q̇ = 0, in units of the estimated rate jitter (see the module doc)."""
QUANTUM_TOL = 1e-6
"""Relative tolerance to which the angle increments of a quantized log are whole counts."""


class _StackGains(Protocol):
    @property
    def window(self) -> float: ...
    @property
    def policy(self) -> StackPolicy: ...


class MeasuredRun(Protocol):
    """What a replay needs of a run: the robot, the ICL window and policy, and the measured
    log (a :class:`~rassor_pin.sim.simulation.SimulationResult` is one). ``param`` is the
    parameterization of the controller's θ."""

    @property
    def robot(self) -> RobotModel: ...
    @property
    def gains(self) -> _StackGains: ...
    @property
    def rate(self) -> float: ...
    @property
    def t(self) -> np.ndarray: ...
    @property
    def q_meas(self) -> np.ndarray: ...
    @property
    def dq_meas(self) -> np.ndarray | None: ...  # None: a log without rates
    @property
    def tau_meas(self) -> np.ndarray: ...


def offset_columns(n: int) -> tuple[str, ...]:
    """Names of the torque-offset nuisance columns of n joints [N·m]."""
    return tuple(f"tau_offset{i + 1}_Nm" for i in range(n))


def drift_columns(n: int) -> tuple[str, ...]:
    """Names of the torque-drift nuisance columns of n joints [N·m/s]."""
    return tuple(f"tau_drift{i + 1}_Nm_per_s" for i in range(n))


def _regressor(run: Any) -> Regressor:
    """The run's regressor: its own, or in its controller's parameterization."""
    reg = getattr(run, "regressor", None)
    return reg if isinstance(reg, Regressor) else Regressor(run.robot, getattr(run, "param", None))


def window_data(
    result: MeasuredRun, regressor: Regressor | None = None, window_s: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every ICL data point (𝒴_k, 𝒯_k) of a run's measured log, as the controller formed it.

    Returns:
        (k, calY, calT, reversals): sample indices (m,), 𝒴 (m, N, p), 𝒯 (m, N) [N·m·s] and,
        per joint, the number of periods in each window with a velocity sign change (m, N),
        for every sample k > n_window (t_k > Δt, eq. 19; before any policy selection), Δt
        being ``window_s`` (default: the controller's).
    """
    reg = regressor or _regressor(result)
    h = 1.0 / float(result.rate)
    nw = max(1, round((window_s or result.gains.window) / h))
    q = np.asarray(result.q_meas, dtype=float)
    v = np.asarray(result.dq_meas, dtype=float)
    tau = np.asarray(result.tau_meas, dtype=float).copy()
    tau[0] = 0.0
    P, Y4 = reg.momentum_y4_batch(q, v)
    ks = np.arange(nw + 1, q.shape[0])
    # τ_meas[j] is the torque measured over [t_{j−1}, t_j]: the interval torques are τ_meas[1:]
    calY, calT, rev = window_batch(
        P, Y4, v, tau[1:], nw, h, coulomb_columns=reg.param.coulomb_columns
    )
    return ks, calY, calT, rev


def _unseen_crossings(dq: np.ndarray, ks: np.ndarray, n: int) -> np.ndarray:
    """Per joint, the periods of each window ending at ``ks`` whose rate may cross 0 between
    samples unseen (the Coulomb sign then flips inside the period and its integral is wrong):
    |q̇| at either end below the largest adjacent |Δq̇| (at the local acceleration q̇ could
    reach 0 within one period: a stop, or friction chatter at rest), shape (m, N)."""
    a = np.abs(dq)
    d = np.abs(np.diff(dq, axis=0))
    near = np.zeros_like(a)
    near[1:] = d
    near[:-1] = np.maximum(near[:-1], d)
    s = a < near
    c = np.concatenate([np.zeros((1, a.shape[1])), np.cumsum(s[:-1] | s[1:], axis=0)])
    return c[ks] - c[ks - n]


def _integrated(result: MeasuredRun, velocity: str) -> bool:
    """Whether :func:`rebuild_stack` uses the velocity-free formulation."""
    if velocity not in VELOCITY_MODES:
        raise ValueError(f"velocity = {velocity!r} must be one of {VELOCITY_MODES}")
    dq = getattr(result, "dq_meas", None)
    if velocity == "measured" and dq is None:
        raise ValueError("velocity = 'measured' needs the log's rates (dq_meas is None)")
    return velocity == "integrated" or (
        velocity == "auto" and (dq is None or is_quantized(result.q_meas))
    )


def least_variance(model: PayloadModel, stacks: list[StackData]) -> StackData:
    """The stack whose masses have the smallest total variance (the first if none is finite)."""
    from .physical import physical_masses

    var = [[e.std_kg**2 for e in physical_masses(model, st).values()] for st in stacks]
    return stacks[int(np.argmin([sum(v) if np.isfinite(v).all() else math.inf for v in var]))]


def efficient_stack(
    result: MeasuredRun, model: PayloadModel, velocity: str = "auto", **kwargs: Any
) -> StackData:
    """:func:`rebuild_stack` (its keywords; stops skipped) on the controller's windows or, with
    measured rates, on one-period windows, by :func:`least_variance`: one period keeps what
    fast transients tell when the rates are exact; noisy rates make its boundary momenta the
    larger error."""
    windows = (None,) if _integrated(result, velocity) else (None, 1 / result.rate)
    kw = {"velocity": velocity, "skip_stops": True, **kwargs}
    return least_variance(model, [rebuild_stack(result, window_s=w, **kw) for w in windows])


def _measured_windows(
    result: MeasuredRun, reg: Regressor, length: float, nw: int, skip_stops: bool
) -> tuple[np.ndarray, ...]:
    """The windows of :func:`rebuild_stack` on measured rates: (ends, 𝒴, 𝒯, rows kept, window
    lengths, ∫ σ dσ for the drift column)."""
    h = 1.0 / float(result.rate)
    ks, calY, calT, rev = window_data(result, reg, length)
    rows = np.ones((ks.size, reg.n), dtype=bool)
    if result.gains.policy.skips_reversals:
        rows = rev == 0
        if skip_stops:
            dq = np.asarray(getattr(result, "dq_meas", None), dtype=float)
            rows &= _unseen_crossings(dq, ks, nw) == 0
    wsum = np.full(ks.size, nw * h)
    ct = np.concatenate([[0.0], np.cumsum(np.asarray(result.t, dtype=float))])
    # τ_meas[j] is read at t_j and held over [t_{j−1}, t_j]: ∫ σ dσ ≈ h Σ t_j (exact for
    # the sensor model's drift d t_j).
    tint = h * (ct[ks + 1] - ct[ks + 1 - nw])
    return ks, calY, calT, rows, wsum, tint


def rebuild_stack(
    result: MeasuredRun,
    *,
    offsets: bool = True,
    drift: bool = False,
    velocity: str = "auto",
    online: bool = False,
    regressor: Regressor | None = None,
    window_s: float | None = None,
    skip_stops: bool = False,
) -> StackData:
    """The history stack of a run, rebuilt from its measured log, with nuisance columns.

    Args:
        result: A :class:`MeasuredRun` (``dq_meas`` ``None`` for a log without rates).
        offsets, drift: Append a torque-offset [N·m], drift [N·m/s] column per joint.
        velocity: One of :data:`VELOCITY_MODES`.
        online: Velocity-free only: leave out the windows whose smoothed state needs samples
            after the log's end (what a :class:`~rassor_pin.estimation.smoothing.FixedLagSmoother`
            has then).
        regressor: The regressor to replay with (default: the run's parameterization).
        window_s: The windows' length [s] (default: the controller's Δt with measured rates,
            :data:`HANN_WINDOW_S` in the velocity-free formulation).
        skip_stops: With measured rates, also leave out rows over an unsampled stop
            (:func:`_unseen_crossings`; the controller keeps them).

    Returns:
        S, b over p + k columns; ``extra`` names the k nuisance columns.

    Raises:
        ValueError: an unknown ``velocity``, or ``"measured"`` without rates.
    """
    dq = getattr(result, "dq_meas", None)
    integrated = _integrated(result, velocity)
    policy = result.gains.policy
    h = 1.0 / float(result.rate)
    reg = regressor or _regressor(result)
    length = window_s or (HANN_WINDOW_S if integrated else result.gains.window)
    n_window = max(4 if integrated else 1, round(length / h))
    if integrated:
        ks, calY, calT, rows, wsum, tint = weighted_window_data(
            result, window_s=length, online=online, regressor=reg
        )
    else:
        ks, calY, calT, rows, wsum, tint = _measured_windows(
            result, reg, length, n_window, skip_stops
        )
    calY, calT = calY * rows[:, :, None], calT * rows
    keep = rows.any(axis=1)
    ks, calY, calT, rows, wsum, tint = (x[keep] for x in (ks, calY, calT, rows, wsum, tint))
    weight = policy.weight(h)
    if policy.freezes and ks.size:
        last = _freeze_index(calY, weight, policy.lambda_stop)
        if last is not None:
            ks, calY, calT, rows, wsum, tint = (
                x[: last + 1] for x in (ks, calY, calT, rows, wsum, tint)
            )
    kernel = hann_kernels(n_window, h)[0] if integrated else np.full(n_window, h)
    st, Ya = _stack(calY, calT, rows, wsum, tint, weight, offsets, drift)
    if not ks.size:
        return dataclasses.replace(st, overlap=float(n_window), rows=0)
    noise = crb.run_noise(
        reg,
        (np.asarray(result.t, dtype=float), np.asarray(result.q_meas, dtype=float), dq),
        (Ya, calT, ks),
        kernel,
        weight,
        (offsets, drift),
        not integrated,
    )
    return crb.NoisyStack(
        st.S, st.b, st.points, st.extra, st.tss, weight, float(n_window), int(rows.sum()), noise
    )


def _stack(
    calY: np.ndarray,
    calT: np.ndarray,
    rows: np.ndarray,
    wsum: np.ndarray,
    tint: np.ndarray,
    weight: float,
    offsets: bool,
    drift: bool,
) -> tuple[StackData, np.ndarray]:
    """S, b of the kept windows with the offset (∫ w dσ) and drift (∫ w σ dσ) columns, and
    the augmented windows 𝒴a."""
    extra: tuple[str, ...] = ()
    cols = [calY]
    n = calY.shape[1]
    if offsets:
        extra += offset_columns(n)
        cols.append(np.eye(n)[None] * wsum[:, None, None] * rows[:, :, None])
    if drift:
        extra += drift_columns(n)
        cols.append(np.eye(n)[None] * tint[:, None, None] * rows[:, :, None])
    Ya = np.concatenate(cols, axis=2)
    S = weight * np.einsum("pri,prj->ij", Ya, Ya)
    b = weight * np.einsum("pri,pr->i", Ya, calT)
    tss = weight * float(np.einsum("pr,pr->", calT, calT))
    return StackData(S, b, int(calY.shape[0]), extra, tss, weight), Ya


def is_quantized(q: np.ndarray) -> bool:
    """Whether every angle increment of a log is a whole number of one count per joint (an
    encoder's readings), the count being the smallest nonzero |Δq|."""
    d = np.abs(np.diff(np.asarray(q, dtype=float), axis=0))
    for j in range(d.shape[1]):
        nz = d[:, j][d[:, j] > 0]
        if nz.size < 2:
            continue
        c = float(nz.min())
        r = nz / c
        if np.max(np.abs(r - np.round(r))) > QUANTUM_TOL * max(1.0, float(r.max())):
            return False
    return bool(np.any(d > 0))


#: The jitter's M(q) is evaluated every this many samples and interpolated linearly between:
#: a convex combination of SPD matrices stays SPD, and over 8 samples (8 ms at 1 kHz) the arm
#: moves a few mrad, far below the accuracy the dead band needs (M without the payloads).
JITTER_MASS_STRIDE = 8


def _empty_mass_matrices(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """M(q) of the robot without its payloads, for many q, (n, N, N)."""
    empty = robot.with_payload_masses({name: 0.0 for name in robot.payload_links})
    import pinocchio as pin

    n = q.shape[0]
    knots = np.unique(np.append(np.arange(0, n, JITTER_MASS_STRIDE), n - 1))
    data = empty.model.createData()
    configs = empty.configs(q[knots])
    Mk = np.empty((knots.size, robot.nv, robot.nv))
    for i, c in enumerate(configs):
        Mi = pin.crba(empty.model, data, c)
        Mk[i] = np.triu(Mi) + np.triu(Mi, 1).T
    if knots.size == n:
        return Mk
    flat = Mk.reshape(knots.size, -1)
    grid = np.arange(n)
    M = np.stack([np.interp(grid, knots, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return M.reshape(n, robot.nv, robot.nv)


def torque_jitter(
    robot: RobotModel, q: np.ndarray, tau_interval: np.ndarray, h: float, half: int
) -> np.ndarray:
    """The rate the applied torque drives faster than a Savitzky–Golay smoother over 2·half + 1
    samples follows: the high-pass part of ∫ M(q)⁻¹ τ dσ, shape (n, N) [rad/s].

    At those frequencies the arm is inertia-dominated, so this is the plant's jitter about
    the smoothed rate (to the error of M without the payloads and of the neglected slow terms).
    """
    from scipy.signal import savgol_filter

    M = _empty_mass_matrices(robot, q[:-1])
    acc = np.linalg.solve(M, np.asarray(tau_interval, dtype=float)[:, :, None])[:, :, 0]
    I0 = np.concatenate([np.zeros((1, q.shape[1])), np.cumsum(acc * h, axis=0)])
    m = min(2 * half + 1, I0.shape[0] - (1 - I0.shape[0] % 2))
    return I0 - savgol_filter(I0, m, smoothing.DEFAULT_ORDER, axis=0, mode="interp")


def hann_kernels(n: int, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-period weights of the Hann window w(s) = sin²(π s / (n h)) over n periods:
    W_i = ∫ w over period i (exact) and D_i = w(s_{i+1}) − w(s_i), shapes (n,)."""
    T = n * h
    s = np.arange(n + 1) * h
    w = np.sin(math.pi * s / T) ** 2
    W = 0.5 * h - T / (4.0 * math.pi) * np.diff(np.sin(2.0 * math.pi * s / T))
    return W, np.diff(w)


def _correlate(x: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Σ_i kernel_i x_{m+i} for every m with the whole kernel inside x (axis 0)."""
    from scipy.signal import fftconvolve

    flat = x.reshape(x.shape[0], -1)
    out = fftconvolve(flat, kernel[::-1, None], mode="valid", axes=0)
    return out.reshape(out.shape[0], *x.shape[1:])


def weighted_window_data(
    result: MeasuredRun,
    *,
    window_s: float = HANN_WINDOW_S,
    lag_s: float = smoothing.DEFAULT_LAG_S,
    online: bool = False,
    regressor: Regressor | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The velocity-free ICL data of a log (see the module doc).

    Returns:
        (k, calY, calT, rows, wsum, tint): window-end samples (m,), 𝒴 (m, N, p), 𝒯 = ∫ w τ
        (m, N), the rows outside the dead band (m, N), ∫ w dσ (m,) and ∫ w σ dσ (m,).
    """
    reg = regressor or _regressor(result)
    h = 1.0 / float(result.rate)
    n = max(4, round(window_s / h))
    q = np.asarray(result.q_meas, dtype=float)
    t = np.asarray(result.t, dtype=float)
    tau = np.asarray(result.tau_meas, dtype=float)[1:]  # interval j → j + 1
    _, v, _ = smoothing.smooth_log(t, q, lag_s=lag_s)
    half = max(round(lag_s / h), 2)
    qb, dq, vb = 0.5 * (q[:-1] + q[1:]), np.diff(q, axis=0), 0.5 * (v[:-1] + v[1:])
    Pm, R = reg.momentum_y4_batch(qb, vb, u=dq)  # M(q̄) Δq; Coriolis and gravity at v̄
    N, r = reg.n, reg.r
    idx = np.arange(N)
    R[:, idx, r + idx] = dq / h  # F_v: the increments, not the smoothed rate
    R[:, idx, r + N + idx] = np.sign(vb)
    W, D = hann_kernels(n, h)
    calY = _correlate(R, W) - _correlate(Pm, D / h)
    calT = _correlate(tau, W)
    ks = np.arange(n, q.shape[0])
    jit = torque_jitter(result.robot, q, tau, h, half)
    c2 = np.cumsum(jit**2, axis=0) / np.arange(1, jit.shape[0] + 1)[:, None]
    band = DEADBAND_K * np.sqrt(c2[np.minimum(ks + half, q.shape[0] - 1)])  # causal at lag L
    from numpy.lib.stride_tricks import sliding_window_view

    vmin = sliding_window_view(np.abs(vb), n, axis=0).min(axis=-1)
    rows = vmin > band
    tint = _correlate(t[1:], W)
    wsum = np.full(ks.size, float(W.sum()))
    if online:
        ok = ks + half <= q.shape[0] - 1
        return ks[ok], calY[ok], calT[ok], rows[ok], wsum[ok], tint[ok]
    return ks, calY, calT, rows, wsum, tint


def _freeze_index(calY: np.ndarray, weight: float, stop: float) -> int | None:
    """Index of the point at which a freezing stack reaches λ_min >= stop (λ_min of a growing
    stack never decreases, so a bisection finds it), or ``None`` if it never does."""
    cS = weight * np.cumsum(np.einsum("pri,prj->pij", calY, calY), axis=0)
    if not is_excited(cS[-1], stop):
        return None
    lo, hi = 0, cS.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if is_excited(cS[mid], stop):
            hi = mid
        else:
            lo = mid + 1
    return lo


@dataclass(frozen=True, eq=False)
class LogSegment:
    """One contiguous segment of a recorded log as a :class:`MeasuredRun`."""

    robot: RobotModel
    gains: _StackGains
    rate: float
    t: np.ndarray
    q_meas: np.ndarray
    tau_meas: np.ndarray
    dq_meas: np.ndarray | None = None
    regressor: Regressor | None = None


def _add(a: StackData, b: StackData) -> StackData:
    """The stack of two independent pieces of data (log segments)."""
    rows = (a.rows or 0) + (b.rows or 0)
    tss = (a.tss or 0.0) + (b.tss or 0.0)
    noise = crb.merge(getattr(a, "noise", None), getattr(b, "noise", None))
    sums = (a.S + b.S, a.b + b.b, a.points + b.points, b.extra, tss, b.weight, b.overlap, rows)
    return crb.NoisyStack(*sums, noise)


def log_stack(
    log: Any,
    robot: RobotModel,
    gains: _StackGains,
    *,
    offsets: bool = True,
    drift: bool = False,
    regressor: Regressor | None = None,
    velocity: str = "integrated",
    window_s: float | None = None,
) -> StackData:
    """The stack of a recorded log, summed over its segments: velocity-free
    (:func:`weighted_window_data`; the log's rate columns, if any, not used) or, with
    ``velocity="measured"``, on the log's rates.

    Args:
        log: A :class:`rassor_pin.io.log_format.RobotLog` (``t``, ``q``, ``dq``, ``tau``
            applied over [t_k, t_{k+1}), ``dt``, ``segments``).
        robot: The robot's model.
        gains: The ICL window and stack policy (e.g. :class:`rassor_pin.control.gains.Gains`).
        offsets, drift: Nuisance columns, as :func:`rebuild_stack`.
        regressor: The regressor (default: the robot's default parameterization).
        velocity, window_s: As :func:`rebuild_stack`.

    Raises:
        ValueError: no segment is longer than one window.
    """
    total: StackData | None = None
    reg = regressor or Regressor(robot)
    n_min = round(HANN_WINDOW_S / float(log.dt)) + 2
    for a, b in log.segments:
        if b - a < n_min:
            continue
        tau = np.asarray(log.tau[a:b], dtype=float)
        seg = LogSegment(
            robot,
            gains,
            1.0 / float(log.dt),
            np.asarray(log.t[a:b], dtype=float),
            np.asarray(log.q[a:b], dtype=float),
            np.concatenate([np.zeros((1, tau.shape[1])), tau[:-1]]),  # over [t_{k−1}, t_k]
            None if velocity == "integrated" else np.asarray(log.dq[a:b], dtype=float),
            reg,
        )
        st = rebuild_stack(seg, offsets=offsets, drift=drift, velocity=velocity, window_s=window_s)
        total = st if total is None else _add(total, st)
    if total is None:
        raise ValueError(f"no segment of the log is longer than {n_min} samples")
    return total
