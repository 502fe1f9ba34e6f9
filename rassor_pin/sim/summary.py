"""Figures of merit of a simulation result, per payload link.

The mass-error metrics follow the paper's §V: RMS of m̂ − m over t ∈ [7 s, end], and the
times after which the error stays below 1 % and 0.1 % of the true mass. The mass history
m̂(t) is causal: the online tracker's readings when the run has one, else θ̂(t) projected onto
the physical θ in the metric of the history stack seen so far (its 10 Hz snapshots).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control.icl import StackData
from ..dynamics.regressor import Regressor
from ..estimation.estimators import DEFAULT_ESTIMATOR, estimate_all, physical_series
from ..estimation.payload_model import PayloadModel
from ..estimation.physical import physical_masses
from ..params import I_G2, I_P2, format_with_std
from .simulation import SimulationResult

__all__ = ["RMS_FROM_S", "RunSummary", "eq17_rms_after", "final_stack", "mass_history",
           "settle_time", "summarize"]  # fmt: skip

RMS_FROM_S = 7.0
"""Start of the paper's RMS window [s] (§V: "the root mean square error after 7 seconds")."""
CHANGED = "the payload changed during the run: the whole run has no one mass (see the tracker)"
_PAPER_NAMES = {"m_reg_true_kg": "mass_true_kg", "m_reg_hat_final_kg": "mass_hat_kg",
                "m_reg_std_kg": "mass_std_kg", "m_reg_crb_std_kg": "crb_std_kg",
                "default_estimator": "estimator",
                "mass_rms_after_7s_g": "rms_after_7s_g",
                "mass_abs_error_final_g": "error_final_g", "time_to_1pct_s": "time_to_1pct_s",
                "time_to_0p1pct_s": "time_to_0p1pct_s"}  # fmt: skip
"""The one-payload robot's figures at the top level under the paper route's names."""


def settle_time(t: np.ndarray, err: np.ndarray, bound: float) -> float | None:
    """First time after which |err| stays below ``bound`` until the end (NaN counts as
    above); ``None`` if it never settles."""
    bad = ~(np.abs(err) < bound)
    if bad[-1]:
        return None
    idx = np.flatnonzero(bad)
    return float(t[0]) if idx.size == 0 else float(t[idx[-1] + 1])


def payload_model(result: SimulationResult) -> PayloadModel:
    """The payload model of the run's robot in its controller's parameterization."""
    return PayloadModel(Regressor(result.robot, result.param))


def mass_history(result: SimulationResult, model: PayloadModel | None = None) -> np.ndarray:
    """m̂(t) of every payload link [kg], (n, P), causal (module doc); NaN where not
    identifiable."""
    if result.m_hat_online is not None:
        return result.m_hat_online
    model = model or payload_model(result)
    out = np.full((result.t.size, len(model.links)), np.nan)
    idx = np.searchsorted(result.t_stack, result.t, side="right") - 1
    for j in range(result.t_stack.size):
        rows = idx == j
        if rows.any() and np.any(result.S_hist[j]):
            out[rows] = physical_series(model, result.theta_hat[rows], result.S_hist[j])
    return out


def eq17_rms_after(result: SimulationResult, t_from: float = RMS_FROM_S) -> float | None:
    """The paper's figure of merit [g]: RMS over t >= t_from of eq. (17) as written,
    m̂_reg = Ĝ2² / (p̂2 g²) − m_ex, along θ̂(t) (no guard: near p̂2 = 0 it is what the paper's
    Fig. 7 would show); ``None`` if not finite or the run is not in the paper's θ."""
    paper = result.robot.paper
    if result.param.kind != "paper" or paper is None:
        return None
    c = paper.constants
    th = result.theta_hat[result.t >= t_from]
    if not th.size:
        return None
    m_true = result.masses_true()[result.t >= t_from, 0] if result.robot.payloads else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        m = th[:, I_G2] ** 2 / (th[:, I_P2] * c.g**2) - c.m_ex
        rms = float(np.sqrt(np.mean((m - m_true) ** 2))) * 1000.0
    return rms if math.isfinite(rms) else None


def final_stack(result: SimulationResult) -> StackData:
    """The run's history stack for the final estimates: rebuilt from the measured log with
    torque-offset and drift columns (so ``physical`` can absorb a torque-sensor bias and
    drift, see :mod:`rassor_pin.estimation.windows`), or the controller's own stack if the run
    is too short for that."""
    from ..estimation.windows import efficient_stack

    velocity = "auto" if result.rate_sensed else "integrated"
    try:
        model = payload_model(result)
        return efficient_stack(result, model, velocity, offsets=True, drift=True)
    except (ValueError, np.linalg.LinAlgError):
        return StackData(np.array(result.S), np.array(result.b), int(result.stack_points))


def _g(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else x


def _link_figures(
    result: SimulationResult, k: int, m_hat: np.ndarray, final: Any
) -> dict[str, Any]:
    """One payload link's figures (masses in kg, errors in g)."""
    t = result.t
    m_true_t = result.masses_true()[:, k]
    m_true = float(m_true_t[-1])
    err_g = (m_hat[:, k] - m_true_t) * 1000.0
    after = t >= RMS_FROM_S
    rms = _g(float(np.sqrt(np.mean(err_g[after] ** 2)))) if after.any() else None
    bound = max(abs(m_true), 1e-9)
    kg = final.kg if final.identifiable and math.isfinite(final.kg) else None
    crb = float(getattr(final, "crb_std_kg", math.nan))  # the tracker's readings have none
    return {
        "mass_true_kg": m_true,
        "mass_hat_kg": kg,
        "mass_std_kg": _g(final.std_kg) if kg is not None else None,
        "crb_std_kg": _g(crb) if kg is not None else None,
        "efficiency": _g(abs(kg - m_true) / crb) if kg is not None and crb > 0 else None,
        "identifiable": kg is not None,
        "reason": final.reason,
        "estimator": "online tracker" if result.tracker is not None else DEFAULT_ESTIMATOR,
        "rms_after_7s_g": rms,
        "error_final_g": None if kg is None else abs(kg - m_true) * 1000.0,
        "time_to_1pct_s": settle_time(t, m_hat[:, k] - m_true_t, 0.01 * bound),
        "time_to_0p1pct_s": settle_time(t, m_hat[:, k] - m_true_t, 0.001 * bound),
    }


def _changed(result: SimulationResult) -> bool:
    """Whether a payload's mass changed or it was dug during the run."""
    moved = result.m_true is not None and np.ptp(result.m_true, axis=0).max() > 0
    return bool(moved or (result.excavating is not None and result.excavating.any()))


@dataclass(frozen=True)
class RunSummary:
    """The figures of one run (SI units; masses in kg, errors in g).

    ``payloads`` holds every payload link's figures; a robot with one payload link also has
    them at the top level under the paper route's names (``m_reg_true_kg``, …).
    """

    payloads: dict[str, dict[str, Any]]
    estimators: dict[str, dict[str, Any]]
    eq17_rms_after_7s_g: float | None
    lambda_min_final: float
    excitation_time_s: float | None
    tracking_error_final: float
    tracking_error_max_after_7s: float | None
    tau_max: list[float]
    theta_true: dict[str, float]
    theta_hat_final: dict[str, float]
    parameterization: str
    duration_s: float
    rate_Hz: float
    policy: str
    stack_points: int
    wall_s: float
    compile_s: float
    real_time_factor: float
    urdf: str | None
    joints: list[str]
    payload_links: list[str]
    gravity_m_s2: float
    q_offset: list[float]
    online: dict[str, dict[str, Any]] | None = None
    trips: list[dict[str, Any]] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def headline(self) -> dict[str, Any] | None:
        """The one payload link's figures (``None`` unless the robot has exactly one)."""
        return next(iter(self.payloads.values())) if len(self.payloads) == 1 else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (non-finite → None)."""
        out: dict[str, Any] = {}
        for key, value in self.__dict__.items():
            if key == "extra":
                out.update(value)
            elif value is None and key in ("online", "trips"):
                continue
            else:
                out[key] = None if isinstance(value, float) and not math.isfinite(value) else value
        h = self.headline
        return out if h is None else {**out, **{k: h[v] for k, v in _PAPER_NAMES.items()}}

    def text(self) -> str:
        """A human summary: one headline per payload link, the trips, then the details."""
        return summary_text(self)


def summarize(result: SimulationResult) -> RunSummary:
    """Figures of merit of a run (see the module docstring)."""
    robot = result.robot
    model = payload_model(result)
    stack = final_stack(result)
    m_hat = mass_history(result, model)
    finals, online, trips = _finals(result, model, stack)
    found = estimate_all(result.theta_hat[-1], model, stack=stack) if model.links else {}
    changed = _changed(result)
    first = {n: {"name": n, "identifiable": False, "reason": CHANGED} if changed else e.to_dict()
             for n, e in found.items()}  # fmt: skip
    e_norm = np.linalg.norm(result.e, axis=1)
    after = result.t >= RMS_FROM_S
    names = result.param.names
    return RunSummary(
        payloads={
            link: _link_figures(result, k, m_hat, finals[link])
            for k, link in enumerate(model.links)
        },
        estimators=first,
        eq17_rms_after_7s_g=None if changed else eq17_rms_after(result),
        lambda_min_final=float(result.lambda_min[-1]) if result.lambda_min.size else 0.0,
        excitation_time_s=result.excitation_time,
        tracking_error_final=float(e_norm[-1]),
        tracking_error_max_after_7s=float(e_norm[after].max()) if after.any() else None,
        tau_max=[float(x) for x in np.abs(result.tau).max(axis=0)],
        theta_true=dict(zip(names, map(float, result.theta_true[-1]), strict=True)),
        theta_hat_final=dict(zip(names, map(float, result.theta_hat[-1]), strict=True)),
        parameterization=result.param.kind,
        duration_s=result.duration,
        rate_Hz=result.rate,
        policy=result.gains.policy.name,
        stack_points=result.stack_points,
        wall_s=result.wall_s,
        compile_s=result.compile_s,
        real_time_factor=result.duration / result.wall_s if result.wall_s > 0 else math.inf,
        urdf=str(robot.urdf_path) if robot.urdf_path else None,
        joints=list(robot.joint_names),
        payload_links=list(robot.payload_links),
        gravity_m_s2=robot.gravity,
        q_offset=[float(x) for x in robot.q_offset],
        online=online,
        trips=trips,
    )


def _finals(
    result: SimulationResult, model: PayloadModel, stack: StackData
) -> tuple[dict[str, Any], Any, Any]:
    """Each link's final estimate (the tracker's when the run has one, else ``physical`` on
    the rebuilt stack), the tracker's readings and its trips."""
    if result.tracker is None:
        return physical_masses(model, stack), None, None
    tr = result.tracker
    readings = {link: tr.mass_estimate(link) for link in model.links}
    online = {link: {"kg": r.kg, "std_kg": r.std_kg, "identifiable": r.identifiable,
                     "since_change_s": r.since_change_s, "changes_s": list(tr.changes[k])}
              for k, (link, r) in enumerate(readings.items())}  # fmt: skip
    return readings, online, [trip.to_dict() for trip in tr.trips()]


# --- the text -----------------------------------------------------------------------------


def _fmt(x: float | None, unit: str = "", fmt: str = ".4g") -> str:
    return "n/a" if x is None else f"{x:{fmt}}{unit}"


def _mass(kg: float | None, std: float | None, ok: bool = True, reason: str = "") -> str:
    """``1.234 ± 0.005 kg``, or ``not identifiable (reason)``: the headline's and the list's."""
    if kg is None or not ok:
        return f"not identifiable ({reason})" if reason else "not identifiable"
    return format_with_std(kg, std if std is not None else float("nan"), "kg")


def _trip_lines(trips: list[dict[str, Any]] | None) -> list[str]:
    if trips is None:
        return []
    out = ["trips (dumped mass):" if trips else "trips: none"]
    for tr in trips:
        status = tr.get("status", "ok")
        note = f"  [{status}: {tr.get('reason', '')}]" if status != "ok" else ""
        out.append(
            f"  {tr['trip']:3d}  {tr['link']:>16s}  at {tr['t_dump_s']:8.2f} s  "
            f"{format_with_std(tr['dumped_kg'], tr['std_kg'], 'kg')}{note}"
        )
    return out


def summary_text(s: RunSummary) -> str:
    """A human summary of a run: one headline per payload link, the trips, then the details."""
    rt = f"real-time factor {s.real_time_factor:.1f}×"
    if s.compile_s > 0.05:
        rt += f"; compiling kernels took {s.compile_s:.1f} s more, once"
    lines = [
        f"simulated {s.duration_s:g} s at {s.rate_Hz:g} Hz in {s.wall_s:.2f} s wall ({rt}), "
        f"policy {s.policy!r}, parameters {s.parameterization!r}",
    ]
    for link, f in s.payloads.items():
        est = _mass(f["mass_hat_kg"], f["mass_std_kg"], reason=f["reason"])
        lines += [
            f"payload {link!r}: true {f['mass_true_kg']:.4g} kg, estimated {est} "
            f"({f['estimator']})",
            f"  RMS error after 7 s: {_fmt(f['rms_after_7s_g'], ' g')}; final error "
            f"{_fmt(f['error_final_g'], ' g')}; error below 1 % from "
            f"{_fmt(f['time_to_1pct_s'], ' s')}, below 0.1 % from "
            f"{_fmt(f['time_to_0p1pct_s'], ' s')}",
        ]
    if s.eq17_rms_after_7s_g is not None:
        lines.append(
            f"  eq. (17), the paper's estimate: RMS after 7 s {_fmt(s.eq17_rms_after_7s_g, ' g')}"
        )
    lines += _trip_lines(s.trips)
    lines += [
        f"excitation: λ_min = {s.lambda_min_final:.4g}, threshold reached at "
        f"{_fmt(s.excitation_time_s, ' s')}; {s.stack_points} stack points",
        f"tracking error at the end: {s.tracking_error_final:.3g}; peak |τ| = "
        + ", ".join(f"{x:.3g}" for x in s.tau_max),
    ]
    reasons = {e.get("reason") for e in s.estimators.values() if not e.get("identifiable")}
    head = f"estimators on the whole run, payload {next(iter(s.payloads), '')!r} (final)"
    if len(reasons) == 1 and not any(e.get("identifiable") for e in s.estimators.values()):
        lines.append(f"{head}: {', '.join(s.estimators)} not identifiable ({reasons.pop()})")
    elif s.estimators:
        lines.append(head + ":")
        for name, e in s.estimators.items():
            ok = bool(e.get("identifiable"))
            val = _mass(e.get("mass_kg"), e.get("std_kg")) if ok else "n/a"
            note = "" if ok else f"  (not identifiable: {e.get('reason', '')})"
            lines.append(f"  {name:18s} {val:>24s}{note}")
    lines.append("θ̂ vs θ:")
    lines += [
        f"  {n:18s} {v:+.8g}  (true {s.theta_true[n]:+.8g})" for n, v in s.theta_hat_final.items()
    ]
    return "\n".join(lines)
