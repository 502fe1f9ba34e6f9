"""``rassor-pin excite``: design an exciting trajectory within RASSOR's constraints.

Optimises an "offset + sum of cosines" trajectory (:mod:`rassor_pin.design.trajectory_design`),
prints the excitation along q = q_d of the paper's trajectory and of the optimised one
(:mod:`rassor_pin.design.excitation`), and writes a scenario that starts on the optimised trajectory
([initial] q = q_d(0), dq = q̇_d(0)).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.icl import StackPolicy
from ..control.trajectory import CosineTrajectory, paper_trajectory
from ..design.excitation import Excitation, excitation, mass_error_prediction
from ..design.trajectory_design import (
    OBJECTIVES,
    ConstraintReport,
    DesignConstraints,
    DesignResult,
    DesignSettings,
    check_constraints,
    design_trajectory,
    drum_tilt,
)
from ..model.loading import LUNAR_GRAVITY, RobotModel, load_model
from .common import (
    CliError,
    add_force_option,
    add_payload_link_option,
    add_robot_options,
    check_output_file,
    number,
    print_json,
    urdf_argument,
    write_file_atomically,
)

__all__ = ["register", "run", "scenario_document", "write_plot"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "excite",
        help="design a trajectory that identifies the regolith mass from the start",
        description="Optimise an offset + sum-of-cosines trajectory (a Fourier series on a "
        "base frequency) that excites every direction of θ along q = q_d, within the arm's "
        "angle range, the drum's tilt from vertical, and the joints' speed, acceleration and "
        "torque limits; print the excitation of the paper's trajectory and of the optimised "
        "one, and write a scenario that starts on the optimised trajectory.",
    )
    add_robot_options(p)
    add_payload_link_option(
        p,
        "the trajectory is designed for every joint within the URDF's position, velocity "
        "and effort limits, and the scenario's [trajectory] has q1 … qN",
    )
    p.add_argument(
        "--regolith-mass",
        metavar="KG",
        type=number("a mass [kg]", low=0.0, low_inclusive=True),
        help="regolith mass m_reg [kg] (URDF's)",
    )
    _add_constraint_options(p)
    _add_search_options(p)
    p.add_argument(
        "--duration",
        metavar="S",
        type=number("a time [s]", low=0.0),
        default=None,
        help="[run] duration of the scenario written [s] (default: max(horizon, 20))",
    )
    p.add_argument("--out", metavar="FILE.toml", help="write the scenario here")
    p.add_argument("--plot", metavar="FILE.png", help="plot both trajectories and λ_min(t)")
    add_force_option(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _add_constraint_options(p: argparse.ArgumentParser) -> None:
    """The §V constraints: arm angle range, drum tilt, joint acceleration."""
    p.add_argument(
        "--q1-range",
        metavar=("LO", "HI"),
        type=number("an arm angle [deg]"),
        nargs=2,
        default=(52.0, 63.0),
        help="arm angle range [deg] (default 52 63: the drum off the ground)",
    )
    p.add_argument(
        "--drum-tilt",
        metavar="DEG",
        type=number("an angle [deg]"),  # its range: DesignConstraints
        default=5.5,
        help="largest angle of the drum's centre of mass from vertical, |q1 + q2 + 90°| "
        "[deg] (default 5.5: the regolith still)",
    )
    p.add_argument(
        "--max-accel",
        metavar="A",
        type=number("an acceleration [rad/s²]"),
        default=5.0,
        help="largest joint acceleration |q̈_i| [rad/s²] (default 5); speed and torque limits "
        "come from the URDF's <limit velocity effort>",
    )


def _add_search_options(p: argparse.ArgumentParser) -> None:
    """What the optimiser optimises, and how hard it works."""
    p.add_argument(
        "--horizon",
        metavar="S",
        type=number("a time [s]", low=0.0),
        default=20.0,
        help="the objective is evaluated on the stack at this time [s] (default 20)",
    )
    p.add_argument(
        "--threshold",
        metavar="L",
        type=number("a λ_min threshold", low=0.0),
        default=1.0,
        help="λ_min threshold for the 'time to threshold' row, Σ with weight 1 per 1 kHz "
        "sample (default 1)",
    )
    p.add_argument(
        "--objective",
        choices=OBJECTIVES,
        default="mass",
        help="mass: smallest predicted error of eq. (17) under sensor noise (default); "
        "lambda_min: largest λ_min{Σ} at the horizon",
    )
    p.add_argument("--harmonics", metavar="K", type=int, default=3, help="harmonics (default 3)")
    p.add_argument("--seed", metavar="N", type=int, default=0, help="seed of the random starts")
    p.add_argument("--fast", action="store_true", help="a quicker, smaller search (a few seconds)")


# --- the scenario file -------------------------------------------------------------------------


def scenario_document(
    trajectory: CosineTrajectory,
    *,
    duration: float = 20.0,
    rate: float = 1000.0,
    urdf: str | None = None,
    gravity: float | None = None,
    regolith_mass: float | None = None,
    q_offset: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """The scenario-file mapping that starts on ``trajectory``: [initial] q = q_d(0),
    dq = q̇_d(0); [trajectory]; [run]; [robot] only with the keys given."""
    q0, dq0, _ = trajectory(0.0)
    doc: dict[str, Any] = {}
    robot: dict[str, Any] = {}
    if urdf is not None:
        robot["urdf"] = urdf
    if gravity is not None:
        robot["gravity"] = float(gravity)
    if regolith_mass is not None:
        robot["regolith_mass"] = float(regolith_mass)
    if q_offset is not None:
        robot["q_offset"] = [float(v) for v in q_offset]
    if robot:
        doc["robot"] = robot
    doc["initial"] = {"q": [float(v) for v in q0], "dq": [float(v) for v in dq0]}
    doc["trajectory"] = {
        "q1": trajectory.joints[0].to_dict(),
        "q2": trajectory.joints[1].to_dict(),
    }
    doc["run"] = {"duration": float(duration), "rate": float(rate)}
    return doc


def _toml(doc: dict[str, Any], header: list[str]) -> str:
    import tomli_w

    return "".join(f"# {line}\n" for line in header) + tomli_w.dumps(doc)


# --- the table ---------------------------------------------------------------------------------


def _fmt_time(t: float | None) -> str:
    return "never" if t is None else f"{t:.2f} s"


def _row(label: str, a: str, b: str) -> str:
    return f"  {label:<34s} {a:>22s}  {b:>22s}"


def _constraint_rows(
    reports: tuple[ConstraintReport, ConstraintReport], c: DesignConstraints, lim: dict
) -> list[str]:
    rows = []
    lo, hi = (math.degrees(v) for v in c.q1_range)

    def q1(r: ConstraintReport) -> str:
        e = r.extremes
        m = min(r.margins["q1_low"], r.margins["q1_high"])
        return (
            f"{math.degrees(e['q1_min']):.2f}–{math.degrees(e['q1_max']):.2f}° "  # type: ignore[arg-type]
            f"({math.degrees(m):+.2f}°)"
        )

    def tilt(r: ConstraintReport) -> str:
        return (
            f"{math.degrees(r.extremes['tilt_max']):.2f}° "  # type: ignore[arg-type]
            f"({math.degrees(r.margins['drum_tilt']):+.2f}°)"
        )

    def pair(r: ConstraintReport, key: str) -> str:
        v = r.extremes[key]
        return f"{v[0]:.2f}, {v[1]:.2f}"  # type: ignore[index]

    rows.append(_row(f"q1 within [{lo:g}°, {hi:g}°] (margin)", q1(reports[0]), q1(reports[1])))
    rows.append(
        _row(
            f"drum tilt <= {math.degrees(c.drum_tilt):g}° (margin)",
            tilt(reports[0]),
            tilt(reports[1]),
        )
    )
    for key, unit, name in (
        ("speed", "rad/s", "|q̇|"),
        ("accel", "rad/s²", "|q̈|"),
        ("torque", "N·m", "|τ|"),
    ):
        limit = ", ".join("∞" if not math.isfinite(v) else f"{v:g}" for v in lim[key])
        rows.append(
            _row(f"max {name} <= [{limit}] {unit}", pair(reports[0], key), pair(reports[1], key))
        )
    ok = ["ok" if r.ok else "violated" for r in reports]
    rows.append(_row("all constraints", ok[0], ok[1]))
    for name, r in zip(("paper", "optimised"), reports, strict=True):
        if not r.ok:
            rows.append(f"    {name} violates: " + ", ".join(sorted(r.violations())))
    return rows


def _summary(
    ex: Excitation, ex_stack: Excitation, pred: Any, report: ConstraintReport
) -> dict[str, Any]:
    return {
        "excitation": ex.to_dict(),
        "lambda_min_default_stack": ex_stack.lambda_min_final,
        "default_stack_weight": ex_stack.weight,
        "predicted_mass_error": {
            "bias_kg": pred.bias_kg,
            "std_kg": pred.std_kg,
            "rms_kg": pred.rms_kg,
        },
        "constraints_ok": report.ok,
        "margins": report.margins,
        "extremes": report.extremes,
    }


# --- the plot ----------------------------------------------------------------------------------


def write_plot(
    path: str | Path,
    trajectories: dict[str, CosineTrajectory],
    excitations: dict[str, Excitation],
    constraints: DesignConstraints,
    robot: RobotModel,
    duration: float,
) -> None:
    """q1(t), the drum tilt, the torque of the true model and λ_min{Σ(t)} (PNG, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..dynamics.paper import batch_Y1

    t = np.linspace(0.0, duration, int(duration * 200) + 1)
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    ax_q1, ax_tilt, ax_tau, ax_lam = axes.ravel()
    lo, hi = (math.degrees(v) for v in constraints.q1_range)
    tilt_max = math.degrees(constraints.drum_tilt)
    lim = constraints.limits(robot)
    for name, traj in trajectories.items():
        q, dq, ddq = traj.evaluate(t)
        ax_q1.plot(t, np.degrees(q[:, 0]), label=name)
        ax_tilt.plot(t, np.degrees(drum_tilt(q)), label=name)
        tau = batch_Y1(q, dq, ddq) @ robot.theta
        (line,) = ax_tau.plot(t, tau[:, 0], label=f"{name}: τ1")
        ax_tau.plot(t, tau[:, 1], "--", color=line.get_color(), label=f"{name}: τ2")
        ex = excitations[name]
        ax_lam.semilogy(ex.t, np.clip(ex.lambda_min, 1e-16, None), label=name)
    for ax, (a, b) in ((ax_q1, (lo, hi)), (ax_tilt, (-tilt_max, tilt_max))):
        ax.axhspan(a, b, color="0.9", zorder=0, label="allowed")
    ax_q1.set(title="arm angle q1", ylabel="q1 [deg]", xlabel="t [s]")
    ax_tilt.set(
        title="drum centre of mass from vertical, q1 + q2 + 90°", ylabel="[deg]", xlabel="t [s]"
    )
    for i, v in enumerate(lim["torque"]):
        if math.isfinite(v):
            ax_tau.axhline(v, color="k", lw=0.6, ls=":" if i else "-")
            ax_tau.axhline(-v, color="k", lw=0.6, ls=":" if i else "-")
    ax_tau.set(
        title="torque of the true model, Y1(q_d, q̇_d, q̈_d) θ", ylabel="[N·m]", xlabel="t [s]"
    )
    thr = next(iter(excitations.values())).threshold
    ax_lam.axhline(thr, color="k", lw=0.6, ls="--", label=f"threshold {thr:g}")
    ax_lam.set(
        title=r"$\lambda_{\min}\{\sum\,\mathcal{Y}_i^T\mathcal{Y}_i\}$ along $q = q_d$ "
        "(weight 1 per 1 kHz sample)",
        xlabel="t [s]",
        ylabel="λ_min",
    )
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- the command -------------------------------------------------------------------------------


def run(args: argparse.Namespace) -> int:
    if args.payload_link:  # any URDF: the general route
        from ..model.loading import LUNAR_GRAVITY, urdf_path
        from .general import run_excite

        general_urdf = urdf_argument(args.urdf) or str(urdf_path())
        g = LUNAR_GRAVITY if args.gravity is None else args.gravity
        return run_excite(general_urdf, args.payload_link, args.out, gravity=g, fast=args.fast,
                          as_json=args.json, force=args.force)  # fmt: skip
    if not 1 <= args.harmonics <= MAX_HARMONICS:
        raise CliError(f"--harmonics {args.harmonics} must be 1 to {MAX_HARMONICS}")
    if args.seed < 0:
        raise CliError(f"--seed {args.seed} must be >= 0")
    urdf = urdf_argument(args.urdf)
    check_output_file(args.out, "--out", inputs=[urdf, args.plot], force=args.force)
    check_output_file(args.plot, "--plot", inputs=[urdf, args.out], force=args.force)
    constraints = DesignConstraints.from_degrees(
        tuple(args.q1_range), args.drum_tilt, args.max_accel
    )
    robot = _robot(args, urdf)
    settings = _settings(args)
    start = time.perf_counter()
    from tqdm import tqdm

    with tqdm(
        desc="excite: local optimisations",
        unit="solve",
        file=sys.stderr,
        leave=False,
        disable=args.quiet,
    ) as bar:
        result: DesignResult = design_trajectory(
            robot,
            constraints,
            settings,
            threshold=args.threshold,
            progress=lambda k: bar.update(k - bar.n),
        )
    wall = time.perf_counter() - start
    ev = _Evaluation.of(result, robot, constraints, settings, args)
    written: dict[str, str] = {}
    if args.out:
        text = _toml(_document(args, result, urdf), _header(args, result, ev))
        write_file_atomically(Path(args.out), lambda p: p.write_text(text, encoding="utf-8"))
        written["scenario"] = str(args.out)
    if args.plot:
        span = max(args.horizon, 20.0)
        write_file_atomically(
            Path(args.plot),
            lambda p: write_plot(p, ev.trajectories, ev.excit, constraints, robot, span),
        )
        written["plot"] = str(args.plot)
    if args.json:
        print_json(_json_report(args, result, ev, constraints, wall, written))
    else:
        print(
            "\n".join(_text_report(args, result, ev, constraints, robot, settings, wall, written))
        )
    return 0


MAX_HARMONICS = 20
"""Most harmonics the search takes (its cost grows with their number; 3 is the default)."""


def _robot(args: argparse.Namespace, urdf: str | None) -> RobotModel:
    gravity = LUNAR_GRAVITY if args.gravity is None else args.gravity
    q_offset = tuple(args.q_offset) if args.q_offset else (0.0, 0.0)
    robot = load_model(urdf, gravity, q_offset=q_offset, with_geometry=False)
    if args.regolith_mass is not None:
        robot = robot.with_regolith_mass(args.regolith_mass)
    return robot


def _settings(args: argparse.Namespace) -> DesignSettings:
    base = DesignSettings.fast() if args.fast else DesignSettings()
    return DesignSettings(
        **{
            **{f: getattr(base, f) for f in base.__dataclass_fields__},
            "horizon": args.horizon,
            "objective": args.objective,
            "harmonics": args.harmonics,
            "seed": args.seed,
            "grid": max(base.grid, 8 * args.harmonics),
        }
    )


@dataclass(frozen=True)
class _Evaluation:
    """The paper's and the optimised trajectory side by side: excitation (weight 1 per
    1 kHz sample, and the default stack's), predicted mass error, constraint margins."""

    trajectories: dict[str, CosineTrajectory]
    excit: dict[str, Excitation]
    stack: dict[str, Excitation]
    preds: dict[str, Any]
    reports: dict[str, ConstraintReport]
    check_span: float

    @classmethod
    def of(
        cls,
        result: DesignResult,
        robot: RobotModel,
        constraints: DesignConstraints,
        settings: DesignSettings,
        args: argparse.Namespace,
    ) -> _Evaluation:
        trajectories = {"paper": paper_trajectory(), "optimised": result.trajectory}
        horizon = args.horizon
        check_span = max(horizon, result.fourier.period, 20.0)
        each = trajectories.items()
        return cls(
            trajectories=trajectories,
            excit={k: excitation(tr, horizon=horizon, threshold=args.threshold) for k, tr in each},
            stack={k: excitation(tr, horizon=horizon, policy=StackPolicy()) for k, tr in each},
            preds={
                k: mass_error_prediction(
                    tr,
                    robot.theta,
                    robot.constants.g,
                    horizon=horizon,
                    dq_noise_std=settings.dq_noise_std,
                    tau_noise_std=settings.tau_noise_std,
                )
                for k, tr in each
            },
            reports={
                k: check_constraints(tr, robot, constraints, duration=check_span) for k, tr in each
            },
            check_span=check_span,
        )

    def summary(self, name: str) -> dict[str, Any]:
        return _summary(self.excit[name], self.stack[name], self.preds[name], self.reports[name])


def _document(args: argparse.Namespace, result: DesignResult, urdf: str | None) -> dict[str, Any]:
    duration = args.duration if args.duration is not None else max(args.horizon, 20.0)
    return scenario_document(
        result.trajectory,
        duration=duration,
        urdf=urdf,
        gravity=args.gravity,
        regolith_mass=args.regolith_mass,
        q_offset=tuple(args.q_offset) if args.q_offset else None,
    )


def _header(args: argparse.Namespace, result: DesignResult, ev: _Evaluation) -> list[str]:
    horizon = args.horizon
    ex = ev.excit["optimised"]
    return [
        "written by `rassor-pin excite`: a trajectory that excites θ along q = q_d, starting on it",
        f"constraints: q1 in [{args.q1_range[0]:g}, {args.q1_range[1]:g}] deg, drum tilt "
        f"<= {args.drum_tilt:g} deg, |q̈| <= {args.max_accel:g} rad/s², URDF speed/torque",
        f"objective {args.objective}, horizon {horizon:g} s, seed {args.seed}; "
        f"lambda_min(Σ, {horizon:g} s) = {ex.lambda_min_final:.4g} "
        f"(paper: {ev.excit['paper'].lambda_min_final:.3g}), weight 1 per 1 kHz sample",
        f"base frequency {result.fourier.omega:.6g} rad/s (period "
        f"{result.fourier.period:.4g} s), {result.fourier.harmonics} harmonics",
    ]


def _json_report(
    args: argparse.Namespace,
    result: DesignResult,
    ev: _Evaluation,
    constraints: DesignConstraints,
    wall: float,
    written: dict[str, str],
) -> dict[str, Any]:
    return {
        "constraints": constraints.to_dict(),
        "objective": args.objective,
        "horizon_s": args.horizon,
        "threshold": args.threshold,
        "seed": args.seed,
        "paper": ev.summary("paper"),
        "optimised": ev.summary("optimised"),
        "trajectory": {
            "q1": result.trajectory.joints[0].to_dict(),
            "q2": result.trajectory.joints[1].to_dict(),
        },
        "base_frequency_rad_s": result.fourier.omega,
        "harmonics": result.fourier.harmonics,
        "optimizer": {
            "wall_s": wall,
            "evaluations": result.evaluations,
            "solves": result.solves,
            "scan": [list(s) for s in result.scan],
        },
        "written": written,
    }


def _text_report(
    args: argparse.Namespace,
    result: DesignResult,
    ev: _Evaluation,
    constraints: DesignConstraints,
    robot: RobotModel,
    settings: DesignSettings,
    wall: float,
    written: dict[str, str],
) -> list[str]:
    horizon = args.horizon
    ep, eo = ev.excit["paper"], ev.excit["optimised"]
    sp, so = ev.stack["paper"], ev.stack["optimised"]
    pp, po = ev.preds["paper"], ev.preds["optimised"]
    lines = [
        f"excitation along q = q_d (no tracking error) over {horizon:g} s; Σ = Σ w 𝒴ᵢᵀ𝒴ᵢ "
        "with w = 1 per 1 kHz sample",
        _row("", "paper §V", "optimised"),
        _row(
            f"λ_min{{Σ}} at {horizon:g} s",
            f"{ep.lambda_min_final:.3e}",
            f"{eo.lambda_min_final:.3e}",
        ),
        _row(
            "  ratio optimised / paper",
            "",
            f"{eo.lambda_min_final / max(ep.lambda_min_final, 1e-300):.3g}",
        ),
        _row(
            f"λ_min, default stack (w = {so.weight:g})",
            f"{sp.lambda_min_final:.3e}",
            f"{so.lambda_min_final:.3e}",
        ),
        _row(
            "λ_min, column-normalized Σ",
            f"{ep.lambda_min_normalized_final:.3e}",
            f"{eo.lambda_min_normalized_final:.3e}",
        ),
        _row("condition number of Σ", f"{ep.condition_final:.3g}", f"{eo.condition_final:.3g}"),
        _row(
            f"time to λ_min >= {args.threshold:g}",
            _fmt_time(ep.time_to_threshold),
            _fmt_time(eo.time_to_threshold),
        ),
        _row(
            "predicted eq.17 bias ± std [kg]",
            f"{pp.bias_kg:+.3g} ± {pp.std_kg:.3g}",
            f"{po.bias_kg:+.3g} ± {po.std_kg:.3g}",
        ),
        f"    (white noise σ_q̇ = {settings.dq_noise_std:g} rad/s, σ_τ = "
        f"{settings.tau_noise_std:g} N·m per 1 kHz sample, reversal-free windows)",
        f"  weakest direction, paper:     {ep.describe_weakest()}",
        f"  weakest direction, optimised: {eo.describe_weakest()}",
        f"constraints (sampled at 5 kHz over {ev.check_span:g} s; worst value per joint):",
        *_constraint_rows(
            (ev.reports["paper"], ev.reports["optimised"]),
            constraints,
            constraints.limits(robot),
        ),
        f"optimiser: {wall:.1f} s, {result.solves} SLSQP solves, {result.evaluations} objective "
        f"evaluations, objective {args.objective}, seed {args.seed}; base frequency "
        f"{result.fourier.omega:.4g} rad/s (period {result.fourier.period:.3g} s), "
        f"{result.fourier.harmonics} harmonics",
    ]
    q0, dq0, _ = result.trajectory(0.0)
    lines.append(
        f"starts on the trajectory: q(0) = [{q0[0]:.6f}, {q0[1]:.6f}] rad, "
        f"q̇(0) = [{dq0[0]:.3g}, {dq0[1]:.3g}] rad/s"
    )
    lines += [f"wrote {k}: {v}" for k, v in written.items()]
    return lines
