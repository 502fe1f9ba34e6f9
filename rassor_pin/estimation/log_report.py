"""The parts of a log estimate after the pass over the data: θ's covariance (corrected for the
overlap of the windows), the conditioning and advice, the verdict, and the judged masses
(:mod:`rassor_pin.estimation.log`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.icl import StackData
from ..params import format_with_std
from . import plausibility
from .estimators import judged, physical_series
from .physical import MassEstimate, fit_physical, not_identifiable, spd_solve

__all__ = [
    "BATCH_WINDOWS",
    "COND_MAX",
    "COND_WEAK",
    "MIN_BATCHES",
    "MIN_WINDOWS",
    "Covariance",
    "StreamLS",
    "Verdict",
    "advice",
    "conditioning",
    "covariance",
    "histories",
    "judge_masses",
    "method_notes",
    "residuals",
    "theta_of_stack",
]

COND_MAX = 1e8
"""Condition number of the column-scaled stacked 𝒴 beyond which θ is reported not identifiable."""
COND_WEAK = 1e4
"""... beyond which the excitation is reported weak (with advice)."""
MIN_WINDOWS = 20
"""Fewest windows for an estimate at all."""
BATCH_WINDOWS = 5
"""Length of the batches of the covariance estimate, in windows Δt."""
MIN_BATCHES = 10
"""Fewest batches for the batch-means covariance to be considered."""
CONSISTENCY_CHI2 = 25.0
"""The URDF's robot with free payloads contradicts the data when its fit's excess residual over
a free fit exceeds this many noise variances per constrained degree of freedom (the statistic
is χ²(dof)/dof under the model, mean 1; measured 0.2–3 on consistent logs, 60–75 under a wrong
g) ..."""
CONSISTENCY_EXCESS = 0.1
"""... and adds more than this fraction to the free fit's residual sum of squares (an effect
too small to matter is not called a contradiction however long the log: 0.4 % on consistent
noisy logs, 150 % under a wrong g)."""
PAPER_ADVICE = {
    "p1": "accelerate the arm (q1) harder, back and forth",
    "p2": "accelerate the drum (q2) harder, back and forth",
    "p3": "accelerate both joints at several different drum angles q2",
    "G1": "move the arm (q1) through a wider range of angles",
    "G2": "move the drum's absolute angle q1 + q2 through a wider range",
    "fv1": "move the arm at several different speeds",
    "fv2": "move the drum at several different speeds",
    "fs1": "move the arm in both directions",
    "fs2": "move the drum in both directions",
}
PAPER_MOTION = (
    "e.g. the paper's trajectory q_d = [1 + 0.1 cos t, −π/2 − (1 + 0.1 cos t) + 0.1 cos 0.3t] "
    "rad excites all nine parameters within about 10 s"
)
ANY_MOTION = "e.g. `rassor-pin excite --urdf FILE` designs a trajectory that excites them"


class StreamLS:
    """Streaming least squares on rows [𝒴 | 𝒯] (p + 1 columns) by QR, plus normal sums with
    extra (nuisance) columns."""

    def __init__(self, p: int, n_extra: int) -> None:
        self.p = p
        self.R = np.zeros((0, p + 1))
        self.n_cols = p + n_extra
        self.S = np.zeros((self.n_cols, self.n_cols))
        self.b = np.zeros(self.n_cols)
        self.tss = 0.0
        self.points = 0
        self.rows = 0

    def add(self, calY: np.ndarray, calT: np.ndarray, extra: np.ndarray | None) -> None:
        m, N, p = calY.shape
        if m == 0:
            return
        rows = np.concatenate([calY.reshape(N * m, p), calT.reshape(N * m, 1)], axis=1)
        self.R = np.asarray(np.linalg.qr(np.vstack([self.R, rows]), mode="r"))
        Ya = calY if extra is None else np.concatenate([calY, extra], axis=2)
        flat = Ya.reshape(N * m, self.n_cols)
        self.S += flat.T @ flat
        self.b += flat.T @ calT.reshape(N * m)
        self.tss += float(calT.reshape(-1) @ calT.reshape(-1))
        self.points += m
        self.rows += int(np.count_nonzero(np.any(calY != 0.0, axis=2)))

    def solve(self) -> tuple[np.ndarray, np.ndarray, float, int]:
        """(θ, (RᵀR)⁻¹, RSS, rank-ok) of the plain p-column problem."""
        p, R = self.p, self.R
        nan = np.full(p, np.nan)
        if R.shape[0] < p + 1:
            return nan, np.full((p, p), np.nan), math.nan, 0
        Rp = R[:p, :p]
        d = np.abs(np.diag(Rp))
        if d.min() <= 1e-14 * max(d.max(), 1e-300):
            return nan, np.full((p, p), np.nan), math.nan, 0
        theta = np.linalg.solve(Rp, R[:p, p])
        Rinv = np.linalg.inv(Rp)
        return theta, Rinv @ Rinv.T, float(R[p, p] ** 2), 1


@dataclass(frozen=True)
class Covariance:
    theta: np.ndarray
    cov: np.ndarray
    cov_naive: np.ndarray
    method: str
    batches: int
    ok: bool


def covariance(ls: StreamLS, batches: dict[tuple[int, int], list[Any]], n: int) -> Covariance:
    """θ_LS and its covariance: n σ² S⁻¹ for windows overlapping n-fold, or batch means when
    those are larger (:mod:`rassor_pin.estimation.log`)."""
    p = ls.p
    theta, RtR_inv, rss, ok = ls.solve()
    cov_naive = np.full((p, p), np.nan)
    if ok and ls.rows > p:
        cov_naive = rss / (ls.rows - p) * RtR_inv
    G_b = len(batches)
    cov, method = cov_naive * n, "overlap"
    if ok and G_b >= MIN_BATCHES:
        S_all = sum(v[1] for v in batches.values())
        scores = np.array([v[0] - v[1] @ theta for v in batches.values()])
        omega = scores.T @ scores * (G_b / (G_b - 1))
        S_inv = np.linalg.pinv(S_all)
        cov_b = S_inv @ omega @ S_inv
        cov_b = 0.5 * (cov_b + cov_b.T)
        if np.trace(cov_b @ S_all) > np.trace(cov @ S_all):
            cov, method = cov_b, "batch"
    return Covariance(theta, cov, cov_naive, method, G_b, bool(ok))


def conditioning(ls: StreamLS, names: tuple[str, ...]) -> tuple[float, float, list[str]]:
    """Condition number of the stacked 𝒴 (columns scaled; raw) and the weakest parameters."""
    cond = cond_raw = math.inf
    p = ls.p
    if ls.R.shape[0] < p:
        return cond, cond_raw, []
    Rp = ls.R[:p, :p]
    sv = np.linalg.svd(Rp, compute_uv=False)
    cond_raw = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    d = np.linalg.norm(Rp, axis=0)
    dead = d <= 1e-9 * max(float(d.max()), 1e-300)
    if dead.any():  # columns the motion does not excite at all
        return cond, cond_raw, [names[i] for i in np.flatnonzero(dead)]
    _, svs, Vt = np.linalg.svd(Rp / d)
    cond = float(svs[0] / svs[-1]) if svs[-1] > 0 else math.inf
    v = Vt[-1]
    return cond, cond_raw, [names[i] for i in np.argsort(-np.abs(v)) if abs(v[i]) > 0.3]


def _hint(name: str, joints: tuple[str, ...], body_links: tuple[str, ...]) -> str:
    """What motion excites a parameter (the paper's θ by name; base parameters by kind)."""
    if name in PAPER_ADVICE:
        return PAPER_ADVICE[name]
    if name[:2] in ("fv", "fs") and name[2:].isdigit():
        j = joints[int(name[2:]) - 1]
        return (
            f"move joint {j!r} at several speeds" if name[:2] == "fv" else f"move {j!r} both ways"
        )
    link, _, par = name.partition(".")
    j = joints[body_links.index(link)] if link in body_links else "the joints"
    if par.startswith("m") and "@" not in par and par != "m":
        return f"accelerate joint {j!r} and the ones below it at several angles"
    if "@g" in par or par == "m":
        return f"move joint {j!r} through a wider range of angles"
    return f"accelerate joint {j!r} harder, back and forth"


def advice(
    log: Any,
    n_windows: int,
    win: float,
    identifiable: bool,
    cond: float,
    weakest: list[str],
    robot: Any,
) -> tuple[str, str]:
    """(reason, advice) when the log is not (or weakly) identifying θ; empty otherwise."""
    motion = PAPER_MOTION if robot.paper is not None else ANY_MOTION
    if n_windows == 0:
        reason = f"no complete window of Δt = {win:g} s in the log"
        return reason, (
            f"the log has no complete window of Δt = {win:g} s (it is {log.duration:.3g} s "
            f"long, in {len(log.segments)} segment(s)): record at least tens of seconds of "
            f"motion of every joint; {motion}"
        )
    if identifiable and cond <= COND_WEAK:
        return "", ""
    what = "; ".join(
        dict.fromkeys(_hint(w, robot.joint_names, robot.body_links) for w in weakest[:4])
    )
    level = "not identifiable" if not identifiable else "weakly excited"
    reason = (
        f"the log does not excite {', '.join(weakest[:4]) or 'θ'} (condition number {cond:.3g})"
    )
    return reason, f"{level}: {reason}: {what or 'move every joint'}; {motion}"


@dataclass(frozen=True)
class Verdict:
    """Whether θ_LS determines the masses, and why not."""

    fit_ok: bool  # enough windows, well conditioned, a physical robot: masses are computed
    identifiable: bool  # ... and consistent with the given g
    reason: str
    advice: str
    warnings: tuple[str, ...] = ()
    contradiction: str = ""  # the data contradict the robot: no mass is reported
    gravity_free: bool = False  # ... and the estimators that do not use g are quoted


NOT_PHYSICAL_ADVICE = (
    "spikes or outliers in the log (read_log drops them unless outliers='keep'), a "
    "torque-sensor offset (estimated unless --no-offsets / tau_offsets=False), torques not in "
    "N·m, the wrong URDF, gravity or q_offset, or forces the model lacks (contact, backlash)"
)


def theta_of_stack(stack: StackData, theta: np.ndarray) -> np.ndarray:
    """θ of the unconstrained least squares on the payload estimators' stack, over θ and its
    nuisance columns (a torque-sensor zero error makes the plain θ_LS unphysical); over θ
    alone when the stack cannot separate the nuisance columns (condition number of the scaled
    normal equations above COND_MAX²); ``theta`` when neither is solvable."""
    p = stack.n_theta
    for k in (stack.S.shape[0], p):
        S, b = stack.S[:k, :k], stack.b[:k]
        d = np.sqrt(np.diag(S))
        if not np.all(d > 0):
            continue
        Ss = S / np.outer(d, d)
        if np.linalg.cond(Ss) <= COND_MAX**2:
            return np.asarray(np.linalg.solve(Ss, b / d) / d)[:p]
    return theta


def consistency(model: Any, stack: StackData) -> tuple[float, float]:
    """(χ²/dof, excess fraction) of the constrained fit (θ = A z + c: the URDF's robot, each
    payload free) against the free least squares on the same stack: the generalized likelihood
    ratio of "this robot" vs "any θ", in noise variances from the free fit's residual
    (overlap-corrected); NaN when the stack cannot tell."""
    fit = fit_physical(model, stack)
    n = stack.S.shape[0]
    if fit is None or stack.tss is None or not stack.rows or stack.rows <= n:
        return math.nan, math.nan
    x, _, rc = spd_solve(stack.S, stack.b)
    rss = float(stack.tss - 2.0 * x @ stack.b + x @ stack.S @ x)
    dof = model.param.n - model.n_unknowns
    if rc <= 0 or dof <= 0 or not rss > 0 or not math.isfinite(fit.excess):
        return math.nan, math.nan
    s2 = rss * stack.overlap / (stack.rows - n)
    return fit.excess / s2 / dof, fit.excess / rss


def _contradiction(model: Any, stack: StackData, robot: Any) -> str:
    chi2, frac = consistency(model, stack)
    if not (chi2 > CONSISTENCY_CHI2 and frac > CONSISTENCY_EXCESS):
        return ""
    return (
        f"{robot.name} with free payload masses fits the data far worse than a free fit "
        f"({chi2:.3g} noise variances per degree of freedom, limit {CONSISTENCY_CHI2:g}; "
        f"{frac:.0%} more residual): the data cannot come from this robot — check the URDF "
        f"(the one the log was recorded with, its payload links), --gravity (g = "
        f"{robot.gravity:g} m/s² given), the joint order and the torque signs and units"
    )


def _changing_payload(log: Any) -> str:
    """Why one mass per link does not describe a log whose excavation flags are set, or ``""``."""
    flags = getattr(log, "excavating", None)
    if flags is None or not np.any(flags):
        return ""
    t = np.asarray(log.t)[np.any(np.asarray(flags, dtype=bool), axis=1)]
    return (
        f"not identifiable: the log's excavating flags are set from t = {t[0]:.4g} s to "
        f"{t[-1]:.4g} s ({t.size} samples): the payload changes during the log, so one mass per "
        "payload link does not describe it: use --track (the mass through each dig and dump, "
        "and the trips), or estimate a stretch of constant payload"
    )


def _unphysical(what: str) -> Verdict:
    return Verdict(
        False,
        False,
        "the least-squares θ̂ is not a physical robot (see the advice)",
        f"not identifiable: {what}: look for {NOT_PHYSICAL_ADVICE}",
        (f"{what}: no mass is reported; look for {NOT_PHYSICAL_ADVICE}",),
    )


def verdict(
    log: Any,
    robot: Any,
    reg: Any,
    win: float,
    ls: StreamLS,
    stack: StackData,
    cv: Covariance,
    cond: float,
    weakest: list[str],
    model: Any = None,
) -> Verdict:
    """Enough windows and conditioning (:func:`advice`), then a θ̂ of the payload estimators'
    stack that is a physical robot, agrees with the given g (:mod:`.plausibility`) and with
    the URDF's robot (:func:`consistency`, when ``model`` is given)."""
    ok = bool(cv.ok and ls.points >= MIN_WINDOWS and cond <= COND_MAX)
    reason, adv = advice(log, ls.points, win, ok, cond, weakest, robot)
    if not ok:
        return Verdict(False, False, reason, adv)
    changing = _changing_payload(log)
    if changing:
        return Verdict(True, False, "the payload changes during the log", changing, (), changing)
    theta = theta_of_stack(stack, cv.theta)
    label = "θ̂" if theta is cv.theta else "θ̂ (fitted with the torque offsets)"
    # Without rate columns the payload stack is the velocity-free one, whose unconstrained
    # inertial columns are poorly determined: there the check is left to the masses.
    if log.velocity_source == "log":
        if reg.param.kind == "paper":
            bad = plausibility.theta_problem(theta, cv.cov, label)
        else:
            q = log.q[:: max(1, log.q.shape[0] // 16)][:16]
            bad = plausibility.mass_matrix_problem(reg, theta, q)
        if bad:
            return _unphysical(f"the least-squares fit is not a physical robot ({bad})")
    g_bad = plausibility.gravity_problem(theta, cv.cov, robot, reg.param.names)
    if g_bad:
        reason = f"the fit contradicts the given g = {robot.gravity:g} m/s² (see the advice)"
        return Verdict(True, False, reason, f"not identifiable: {g_bad}", (), g_bad, True)
    bad = _contradiction(model, stack, robot) if model is not None and model.links else ""
    if bad:
        reason = "the data contradict the robot model (see the advice)"
        return Verdict(True, False, reason, f"not identifiable: {bad}", (), bad)
    return Verdict(True, True, reason, adv)


def judge_masses(
    masses: dict[str, MassEstimate], v: Verdict, robot: Any, link: str | None = None
) -> tuple[dict[str, MassEstimate], tuple[str, ...]]:
    """Masses outside the URDF's plausible range, or too uncertain, made not identifiable
    (with the reason), negative ones within their noise at 0 kg (:func:`judged`); all of them
    when the data contradict the robot (a warning then quotes, for a wrong g, the estimators
    that do not use g). Keys: estimator names (``link`` given) or
    payload links (each judged against its own limit)."""
    if v.contradiction:
        free = [
            f"{name} {format_with_std(m.kg, m.std_kg, 'kg')}"
            for name, m in masses.items()
            if v.gravity_free and name in plausibility.GRAVITY_FREE_ESTIMATORS and m.identifiable
        ]
        quoted = (
            f"; the estimators that do not use g give {', '.join(free)} (right if the URDF's a1 is)"
            if free
            else ""
        )
        out = {n: not_identifiable(m.name, v.reason, m.link) for n, m in masses.items()}
        return out, (f"{v.contradiction}; no mass is reported{quoted}",)
    limits = {
        key: plausibility.payload_limit(robot, link or m.link or None) for key, m in masses.items()
    }
    return {key: judged(m, limits[key]) for key, m in masses.items()}, ()


def histories(acc: Any, model: Any) -> dict[str, np.ndarray]:
    """m̂(t) per payload link of the batch LS (projected in its own stack's metric) and of the
    ICL replay, λ_min(t)."""
    items = acc.hist.items
    P = len(model.links)
    hist_t = np.array([x[0] for x in items]) if items else np.zeros(0)
    m_ls = np.full((hist_t.size, P), np.nan)
    m_icl = np.full((hist_t.size, P), np.nan)
    for i, (_, th_i, th_icl, _, S_i) in enumerate(items):
        if np.all(np.isfinite(th_i)) and np.any(S_i):
            m_ls[i] = physical_series(model, th_i[None], S_i)[0]
            if th_icl is not None:
                m_icl[i] = physical_series(model, th_icl[None], S_i)[0]
    lam = np.array([x[3] for x in items]) if items else np.zeros(0)
    return {"t": hist_t, "m_ls": m_ls, "m_icl": m_icl, "lambda_min": lam}


def residuals(
    acc: Any, theta: np.ndarray, win: float
) -> tuple[dict[str, np.ndarray], tuple[float, ...]]:
    """(𝒯 − 𝒴θ_LS) on the kept windows, and its RMS / Δt per joint on the independent ones."""
    items = acc.resid.items
    if not (items and np.all(np.isfinite(theta))):
        return {"t": np.zeros(0), "r": np.zeros((0, acc.N))}, (math.nan,) * acc.N
    rt = np.array([x[0] for x in items])
    r = np.array([x[2] - x[1] @ theta for x in items])
    ind = np.array([x[3] for x in items])
    ri = r[ind] if ind.any() else r
    return {"t": rt, "r": r}, tuple(
        float(np.sqrt(np.mean(ri[:, j] ** 2)) / win) for j in range(acc.N)
    )


def method_notes(setup: Any, acc: Any, cv: Covariance, gains: Any, tau_offsets: bool) -> list[str]:
    """What the estimate did, for the notes."""
    n, win, G_b = setup.n, setup.win, cv.batches
    if cv.method == "batch":
        how = f"batch means over {G_b} batches of {BATCH_WINDOWS * win:g} s, larger than n σ² S⁻¹"
    elif G_b >= MIN_BATCHES:
        how = f"n σ² S⁻¹ with n = {n}, not smaller than a batch-means estimate"
    else:
        how = f"n σ² S⁻¹ with n = {n}; too few batches ({G_b}) for a batch-means check"
    skipped = (
        f" ({acc.skipped} windows with a velocity reversal left out by the stack policy)"
        if acc.skipped
        else ""
    )
    notes = [
        f"batch least squares in the {setup.reg.param.kind} parameters over {acc.ls.points} "
        f"windows of Δt = {win:.6g} s{skipped}; θ's covariance corrected for the overlap of "
        f"the windows ({how})"
    ]
    if acc.est is not None:
        froze = (
            " (the paper policy froze its stack at the excitation time)"
            if gains.policy.freezes
            else ""
        )
        notes.append(
            "ICL replay: the update law (26) without its tracking term Γ Y2ᵀ r (a log has no "
            "desired trajectory): gradient = 0, θ̂(0) = 0, stack policy "
            f"{gains.policy.name!r}{froze}"
        )
    if tau_offsets:
        notes.append(
            "the payload masses come with a constant torque offset per joint (see their details)"
        )
    return notes
