"""The human text of a :class:`~rassor_pin.sim.summary.RunSummary`: one headline per payload
link, the trips, then the details — the same numbers everywhere (the headline's mass is the
estimator row marked as the default)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..params import format_with_std

if TYPE_CHECKING:
    from .summary import RunSummary

__all__ = ["summary_text"]


def _g(x: float | None, unit: str = "", fmt: str = ".4g") -> str:
    return "n/a" if x is None else f"{x:{fmt}}{unit}"


def _link_line(link: str, f: dict[str, Any]) -> list[str]:
    kg, std = f["mass_hat_kg"], f["mass_std_kg"]
    est = (
        format_with_std(kg, std if std is not None else float("nan"), "kg")
        if kg is not None
        else f"not identifiable ({f['reason']})"
    )
    return [
        f"payload {link!r}: true {f['mass_true_kg']:.4g} kg, estimated {est} ({f['estimator']})",
        f"  RMS error after 7 s: {_g(f['rms_after_7s_g'], ' g')}; final error "
        f"{_g(f['error_final_g'], ' g')}; error below 1 % from {_g(f['time_to_1pct_s'], ' s')}, "
        f"below 0.1 % from {_g(f['time_to_0p1pct_s'], ' s')}",
    ]


def _trip_lines(trips: list[dict[str, Any]] | None) -> list[str]:
    if trips is None:
        return []
    if not trips:
        return ["trips: none"]
    out = ["trips (dumped mass):"]
    for tr in trips:
        status = f"  [{tr['status']}: {tr.get('reason', '')}]" if tr.get("status", "ok") != "ok" else ""
        out.append(
            f"  {tr['trip']:3d}  {tr['link']:>16s}  at {tr['t_dump_s']:8.2f} s  "
            f"{format_with_std(tr['dumped_kg'], tr['std_kg'], 'kg')}{status}"
        )
    return out


def summary_text(s: RunSummary) -> str:
    """A human summary of a run."""
    rt = f"real-time factor {s.real_time_factor:.1f}×"
    if s.compile_s > 0.05:
        rt += f"; compiling kernels took {s.compile_s:.1f} s more, once"
    lines = [
        f"simulated {s.duration_s:g} s at {s.rate_Hz:g} Hz in {s.wall_s:.2f} s wall ({rt}), "
        f"policy {s.policy!r}, parameters {s.parameterization!r}",
    ]
    for link, f in s.payloads.items():
        lines += _link_line(link, f)
    if s.eq17_rms_after_7s_g is not None or "eq17" in s.estimators:
        lines.append(f"  eq. (17), the paper's estimate: RMS after 7 s {_g(s.eq17_rms_after_7s_g, ' g')}")
    lines += _trip_lines(s.trips)
    lines += [
        f"excitation: λ_min = {s.lambda_min_final:.4g}, threshold reached at "
        f"{_g(s.excitation_time_s, ' s')}; {s.stack_points} stack points",
        f"tracking error at the end: {s.tracking_error_final:.3g}; peak |τ| = "
        + ", ".join(f"{x:.3g}" for x in s.tau_max),
    ]
    if s.estimators:
        first = next(iter(s.payloads), "")
        lines.append(f"estimators on the whole run, payload {first!r} (final):")
        for name, est in s.estimators.items():
            kg, std = est.get("mass_kg"), est.get("std_kg")
            val = format_with_std(kg, std if std is not None else float("nan"), "kg") if kg is not None else "n/a"
            note = "" if est.get("identifiable") else f"  (not identifiable: {est.get('reason', '')})"
            lines.append(f"  {name:18s} {val:>24s}{note}")
    lines.append("θ̂ vs θ:")
    for name, hat in s.theta_hat_final.items():
        lines.append(f"  {name:18s} {hat:+.8g}  (true {s.theta_true[name]:+.8g})")
    return "\n".join(lines)
