"""Long-dig cycles on an independent plant: detection, recovery and the trip ledger.

The plant is neither the project's controller nor its simulator: a PD + feed-forward law on a
wrong nominal payload (:data:`NOMINAL_KG`) and the URDF's friction ×1.2 drives its own RK4 on
Pinocchio's ABA at 5 kHz (:class:`RK4Plant`: the Coulomb sign held over each substep, the torque
held over each 1 ms period, the excavation torques changing every substep).
Each seed draws a cycle: an empty haul, then dig–haul–dump–haul trips with digs of 1–60 s
(log-uniform), fills of 0.8–3.5 kg, partial dumps leaving 0–0.3 kg, Gauss–Markov excavation
torques of 0.6–1.0 N·m spread (33 ms correlation time) on the arm and the drum during digs and
dumps, and the standard noise (σ_q 1e-4 rad, σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m). On
``rassor_full.urdf`` the front and rear drums dig and dump at their own times.

Each log is replayed through :func:`rassor_pin.estimation.track.track_log` with the
``excavating`` flags and without them. Printed: per route, the recovery time after each
interval (until the estimate is within :data:`TOL_G` for the rest of the haul), false and
missed changes, the ledger against the truth (trips found exactly, worst error, errors within
3σ, uncertain trips), the cold start (time to 30 g from the start of motion), and the prior's
effect on a URDF with a 10 % wrong arm mass::

    python benchmarks/bench_long_digs.py [--quick] [--seeds N] [--robot rassor|rassor_full]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass

import numba
import numpy as np
import pinocchio as pin

from rassor_pin.dynamics.parameterization import paper_parameterization
from rassor_pin.estimation.online import TrackerSettings
from rassor_pin.estimation.track import MassTrack, track_log
from rassor_pin.model.loading import load_model
from rassor_pin.model.robot import RobotModel
from rassor_pin.params import PAPER_Q0
from rassor_pin.sim.excavation import Excavation, PayloadSchedule

TOL_G = 30.0
"""The issue's band [g]."""
RATE = 1000.0
"""Log and control rate [Hz]."""
SUBSTEPS = 5
"""RK4 steps per period (5 kHz)."""
NOMINAL_KG = 1.5
"""The feed-forward's payload mass (the truth goes 0–3.5 kg)."""
KP, KD = (150.0, 15.0), (20.0, 2.0)
"""PD gains of the arm and drum joints [N·m/rad, N·m·s/rad] (≈ 10 rad/s closed loop)."""
NOISE = (1e-4, 1e-3, 0.01)
"""σ_q [rad], σ_q̇ [rad/s], σ_τ [N·m]: the standard noise."""
CORRELATION_S = 0.033
HAUL_S = 8.0
DUMP_S = (1.0, 2.0)
DIG_S = (1.0, 60.0)
FILL_KG = (0.8, 3.5)
LEFT_KG = (0.0, 0.3)
SPREAD_NM = (0.6, 1.0)
FIRST_HAUL_S = 6.0
STARTS = {"rest": 2.0, "paper": 0.0}
"""How a run starts: at rest on q_d(0), held this long before the motion starts [s]
(``"rest"``), or at rest in the paper's §V initial state, the motion starting at once (the
PD's transient: ``"paper"``)."""


@dataclass(frozen=True)
class Cycle:
    """One link's truth: its mass schedule, excavation intervals and dumps (t_end, kg)."""

    schedule: PayloadSchedule
    excavation: Excavation
    dumps: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Log:
    """A plant log in the :class:`~rassor_pin.estimation.log.SampledLog` shape, + the truth."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    tau: np.ndarray
    dt: float
    excavating: np.ndarray  # (n, P)
    m_true: np.ndarray  # (n, P)
    cycles: tuple[Cycle, ...]
    path: None = None
    velocity_source: str = "log"
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()

    @property
    def segments(self) -> tuple[tuple[int, int], ...]:
        return ((0, self.t.size),)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


def draw_cycle(rng: np.random.Generator, trips: int, t0: float, seed: int) -> Cycle:
    """A random cycle of ``trips`` dig–haul–dump–haul trips after an empty haul to t0."""
    pts, intervals, dumps = [(0.0, 0.0)], [], []
    t, m = t0, 0.0
    for _ in range(trips):
        dig = math.exp(rng.uniform(*np.log(DIG_S)))
        fill = rng.uniform(*FILL_KG)
        pts += [(t, m), (t + dig, fill)]
        intervals.append((t, t + dig))
        t += dig + HAUL_S
        dump, left = rng.uniform(*DUMP_S), rng.uniform(*LEFT_KG)
        pts += [(t, fill), (t + dump, left)]
        intervals.append((t, t + dump))
        dumps.append((t + dump, fill - left))
        t, m = t + dump + HAUL_S, left
    pts.append((t, m))
    spread = tuple(rng.uniform(*SPREAD_NM, size=2))
    means = tuple(rng.uniform(-0.5, 0.5, size=2))
    exc = Excavation(
        tuple(intervals),
        (means[0], spread[0]),
        (means[1], spread[1]),
        correlation_time_s=CORRELATION_S,
        seed=seed,
    )
    return Cycle(PayloadSchedule(tuple(pts)), exc, tuple(dumps))


@numba.njit(cache=True)
def _arm_terms(th, q1, q2, v1, v2):  # type: ignore[no-untyped-def]
    """One paper arm's M(q) entries and V_m q̇ + G + F_v q̇ (eqs 2–5)."""
    p1, p2, p3, G1, G2, fv1, fv2 = th[0], th[1], th[2], th[3], th[4], th[5], th[6]
    c2, s2, c12 = math.cos(q2), math.sin(q2), math.cos(q1 + q2)
    h1 = -p3 * s2 * (2 * v1 * v2 + v2 * v2) + G1 * math.cos(q1) + G2 * c12 + fv1 * v1
    h2 = p3 * s2 * v1 * v1 + G2 * c12 + fv2 * v2
    return p1 + 2 * p3 * c2, p2 + p3 * c2, p2, h1, h2


@numba.njit(cache=True)
def _arm_accel(th, q1, q2, v1, v2, u1, u2):  # type: ignore[no-untyped-def]
    """q̈ = M⁻¹ (u − h) of one arm (the Coulomb torque already in u)."""
    m11, m12, m22, h1, h2 = _arm_terms(th, q1, q2, v1, v2)
    det = m11 * m22 - m12 * m12
    r1, r2 = u1 - h1, u2 - h2
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det


@numba.njit(cache=True)
def _arm_rk4(th, x, u1, u2, dt):  # type: ignore[no-untyped-def]
    """x = [q1, q2, v1, v2] over dt by RK4 under u (the sign of q̇ held at the start)."""
    u1 -= th[7] * np.sign(x[2])
    u2 -= th[8] * np.sign(x[3])
    k = np.zeros((4, 4))
    y = x.copy()
    for s in range(4):
        if s:
            y = x + (0.5 * dt if s < 3 else dt) * k[s - 1]
        a1, a2 = _arm_accel(th, y[0], y[1], y[2], y[3], u1, u2)
        k[s, 0], k[s, 1], k[s, 2], k[s, 3] = y[2], y[3], a1, a2
    return x + dt / 6 * (k[0] + 2 * k[1] + 2 * k[2] + k[3])


@numba.njit(cache=True)
def _closed_loop(th0, per_kg, th_nom, mass, active, mu, sd, desired, q0, gains, limit, noise,
                 seed, substeps, corr_s, h, Q, DQ, TAU):  # type: ignore[no-untyped-def]  # fmt: skip
    """Every run and arm over every period: PD + feed-forward (θ_nom at q_d) held over the
    period, RK4 substeps under the Gauss–Markov excavation torques (module doc)."""
    np.random.seed(seed)  # noqa: NPY002 (numba's np.random: the in-kernel RNG, seeded per run)
    n_t, B, A = mass.shape
    a = math.exp(-h / substeps / corr_s)
    x = np.zeros((B, A, 4))
    gm = np.zeros((B, A, 2))
    for b in range(B):
        for j in range(A):
            x[b, j, :2] = q0[j]
    tau = np.zeros(2)
    for k in range(n_t):
        for b in range(B):
            for j in range(A):
                qd, dqd, ddqd = desired[k, j, 0], desired[k, j, 1], desired[k, j, 2]
                m11, m12, m22, h1, h2 = _arm_terms(th_nom, qd[0], qd[1], dqd[0], dqd[1])
                ff1 = m11 * ddqd[0] + m12 * ddqd[1] + h1 + th_nom[7] * math.tanh(dqd[0] / 1e-3)
                ff2 = m12 * ddqd[0] + m22 * ddqd[1] + h2 + th_nom[8] * math.tanh(dqd[1] / 1e-3)
                for i in range(2):
                    qm = x[b, j, i] + noise[0] * np.random.standard_normal()  # noqa: NPY002
                    dqm = x[b, j, 2 + i] + noise[1] * np.random.standard_normal()  # noqa: NPY002
                    pd = gains[0, i] * (qd[i] - qm) + gains[1, i] * (dqd[i] - dqm)
                    tau[i] = min(max((ff1 if i == 0 else ff2) + pd, -limit[j, i]), limit[j, i])
                    Q[k, b, 2 * j + i], DQ[k, b, 2 * j + i] = qm, dqm
                    TAU[k, b, 2 * j + i] = tau[i] + noise[2] * np.random.standard_normal()  # noqa: NPY002
                th = th0 + mass[k, b, j] * per_kg
                on = active[k, b, j]
                if on and (k == 0 or not active[k - 1, b, j]):
                    for i in range(2):
                        gm[b, j, i] = mu[b, j, i] + sd[b, j, i] * np.random.standard_normal()  # noqa: NPY002
                for _ in range(substeps):
                    for i in range(2):
                        w = sd[b, j, i] * math.sqrt(1 - a * a) * np.random.standard_normal()  # noqa: NPY002
                        gm[b, j, i] = mu[b, j, i] + a * (gm[b, j, i] - mu[b, j, i]) + w
                    u1 = tau[0] + (gm[b, j, 0] if on else 0.0)
                    u2 = tau[1] + (gm[b, j, 1] if on else 0.0)
                    x[b, j] = _arm_rk4(th, x[b, j], u1, u2, h / substeps)


def paper_arms(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """(θ₀, ∂θ/∂m) of a robot made of paper arms (rassor, rassor_full), its closed forms
    checked against Pinocchio's ABA on the robot itself at random states and masses."""
    one = load_model("rassor.urdf", with_geometry=False)
    par = paper_parameterization(one)
    th0 = par.theta_of(one.with_payload_masses({"regolith": 0.0}))
    per_kg = par.theta_of(one.with_payload_masses({"regolith": 1.0})) - th0
    rng = np.random.default_rng(0)
    A = robot.nv // 2
    for _ in range(5):
        m = rng.uniform(0, 4, A)
        q, v, tau = (rng.uniform(-2, 2, 2 * A) for _ in range(3))
        mine = []
        for j in range(A):
            th = th0 + m[j] * per_kg
            u = tau[2 * j : 2 * j + 2] - th[7:9] * np.sign(v[2 * j : 2 * j + 2])
            mine += _arm_accel(th, *q[2 * j : 2 * j + 2], *v[2 * j : 2 * j + 2], *u)
        model = robot.with_payload_masses(dict(zip(robot.payload_links, m, strict=True)))
        f = tau - model.model.damping * v - model.model.friction * np.sign(v)
        ref = pin.aba(model.model, model.model.createData(), model.config(q), v, f)
        if not np.allclose(mine, ref, rtol=1e-9, atol=1e-9):
            raise AssertionError(f"closed-form arms differ from Pinocchio: {mine} vs {ref}")
    return th0, per_kg


@dataclass(frozen=True)
class Run:
    """One run of a batch: its cycles per arm and its duration [s]."""

    cycles: tuple[Cycle, ...]
    duration: float


def _gm_params(runs: list[Run]) -> tuple[np.ndarray, np.ndarray]:
    mu = np.array([[[c.excavation.arm_torque[0], c.excavation.drum_torque[0]]
                    for c in r.cycles] for r in runs])  # fmt: skip
    sd = np.array([[[c.excavation.arm_torque[1], c.excavation.drum_torque[1]]
                    for c in r.cycles] for r in runs])  # fmt: skip
    return mu, sd


def run_batch(robot: RobotModel, runs: list[Run], seed: int, start: str = "rest") -> list[Log]:
    """The closed loop of every run at once (module doc), logged at 1 kHz."""
    th0, per_kg = paper_arms(robot)
    B, A, h = len(runs), robot.nv // 2, 1.0 / RATE
    n_t = round(max(r.duration for r in runs) * RATE) + 1
    t = np.arange(n_t) * h
    mass = np.stack([np.stack([c.schedule.mass(t) for c in r.cycles], -1) for r in runs], 1)
    active = np.stack([np.stack([c.excavation.active(t) for c in r.cycles], -1) for r in runs], 1)
    th_nom = th0 + NOMINAL_KG * per_kg
    th_nom[5:] *= 1.2
    desired = _desired(t - STARTS[start], np.array([1.0, 0.8])[:A])
    q0 = np.tile(PAPER_Q0, (A, 1)) if start == "paper" else desired[0, :, 0].copy()
    mu, sd = _gm_params(runs)
    Q, DQ, TAU = (np.empty((n_t, B, 2 * A)) for _ in range(3))
    limit = np.asarray(robot.effort_limit, dtype=float).reshape(A, 2)
    _closed_loop(th0, per_kg, th_nom, mass, active, mu, sd, desired, q0, np.array([KP, KD]),
                 limit, np.array(NOISE), seed, SUBSTEPS, CORRELATION_S, h, Q, DQ, TAU)  # fmt: skip
    out = []
    for b, r in enumerate(runs):
        m = round(r.duration * RATE) + 1
        out.append(Log(t[:m], Q[:m, b], DQ[:m, b], TAU[:m, b], h, active[:m, b], mass[:m, b],
                       r.cycles))  # fmt: skip
    return out


def _desired(t: np.ndarray, freq: np.ndarray):  # type: ignore[no-untyped-def]
    """The paper's haul motion on each arm (arm a at freq[a]× its speed) at the runs' times
    t (n,), held at its start before t = 0: (n, A, 3 [q, q̇, q̈], 2)."""
    t = t[..., None]
    w = freq * (t >= 0)
    s = np.maximum(t, 0.0) * freq
    c1, s1, c3, s3 = np.cos(s), np.sin(s), np.cos(0.3 * s), np.sin(0.3 * s)
    q1 = 1.0 + 0.1 * c1
    q2 = -math.pi / 2 - q1 + 0.1 * c3
    d1 = -0.1 * s1 * w
    d2 = -d1 - 0.03 * s3 * w
    a1 = -0.1 * c1 * w * w
    a2 = -a1 - 0.009 * c3 * w * w
    return np.stack([np.stack([q1, q2], -1), np.stack([d1, d2], -1), np.stack([a1, a2], -1)], -2)


# --- figures ---------------------------------------------------------------------------------


def recovery_times(track: MassTrack, log: Log) -> list[float]:
    """Per interval of every link: time from its end until |error| <= TOL_G for the rest of
    the haul (inf if never)."""
    out = []
    for k, cyc in enumerate(log.cycles):
        truth = cyc.schedule.mass(track.t)
        err = np.abs(track.kg[:, k] - truth) * 1e3
        ivs = cyc.excavation.intervals
        nexts = [a for a, _ in ivs[1:]] + [log.t[-1]]
        for (_, end), nxt in zip(ivs, nexts, strict=True):
            sel = (track.t >= end) & (track.t < nxt)
            bad = ~(err[sel] <= TOL_G)
            if not sel.any() or bad[-1]:
                out.append(math.inf)
                continue
            idx = np.flatnonzero(bad)
            out.append(float(track.t[sel][idx[-1] + 1] - end) if idx.size else 0.0)
    return out


def cold_start(track: MassTrack, log: Log, t_motion: float = 0.0) -> float:
    """Time from the start of motion until every link is within TOL_G for the rest of the
    first haul (inf if never)."""
    worst = 0.0
    for k, cyc in enumerate(log.cycles):
        end = cyc.excavation.intervals[0][0]
        sel = track.t < end
        err = np.abs(track.kg[sel, k] - cyc.schedule.mass(track.t[sel])) * 1e3
        bad = ~(err <= TOL_G)
        if bad[-1]:
            return math.inf
        idx = np.flatnonzero(bad)
        worst = max(worst, float(track.t[sel][idx[-1] + 1] - t_motion) if idx.size else 0.0)
    return worst


def change_counts(track: MassTrack, log: Log) -> tuple[int, int]:
    """(false, missed) changes: a change is true when it falls in an interval or within 1 s
    after its end; an interval with no change in it or within 1 s after it is missed."""
    false = missed = 0
    for k, cyc in enumerate(log.cycles):
        ch = np.asarray(track.changes_s[k])
        ivs = cyc.excavation.intervals
        hit = np.zeros(len(ivs), dtype=bool)
        for c in ch:
            j = [i for i, (a, b) in enumerate(ivs) if a <= c <= b + 1.0]
            if j:
                hit[j[0]] = True
            else:
                false += 1
        missed += int((~hit).sum())
    return false, missed


@dataclass
class Ledger:
    """The ledger against the truth, one run."""

    true_trips: int = 0
    listed: int = 0  # trips with status "ok"
    uncertain: int = 0
    matched: int = 0  # "ok" trips within 3 s of a true dump
    spurious: int = 0  # "ok" trips with no true dump
    worst_pct: float = 0.0
    within_3sigma: int = 0
    z: list[float] = dataclasses.field(default_factory=list)


def ledger(track: MassTrack, log: Log) -> Ledger:
    out = Ledger()
    for k, cyc in enumerate(log.cycles):
        link = track.links[k]
        mine = [tr for tr in track.trips if tr.link == link]
        ok = [tr for tr in mine if getattr(tr, "status", "ok") == "ok"]
        out.true_trips += len(cyc.dumps)
        out.listed += len(ok)
        out.uncertain += len(mine) - len(ok)
        for tr in ok:
            near = [kg for t_end, kg in cyc.dumps if abs(tr.t_dump_s - t_end) < 3.0]
            if not near:
                out.spurious += 1
                continue
            out.matched += 1
            err = tr.dumped_kg - near[0]
            out.worst_pct = max(out.worst_pct, 100 * abs(err) / near[0])
            z = abs(err) / tr.std_kg if tr.std_kg > 0 else math.inf
            out.z.append(z)
            out.within_3sigma += int(z <= 3.0)
    return out


# --- runs ------------------------------------------------------------------------------------


def robot_of(name: str, arm_scale: float = 1.0) -> RobotModel:
    """The shipped robot, its payloads emptied; ``arm_scale`` scales the arm links' masses
    (a wrong URDF)."""
    robot = load_model(f"{name}.urdf", with_geometry=True)
    if arm_scale != 1.0:
        text = robot.urdf_text
        for arm in [b for b in robot.body_links if b.endswith("arm")]:
            i = text.index(f'<link name="{arm}">')
            j = text.index('<mass value="', i) + len('<mass value="')
            e = text.index('"', j)
            text = text[:j] + repr(float(text[j:e]) * arm_scale) + text[e:]
        robot = load_model(urdf_string=text, with_geometry=True)
    return robot.with_payload_masses({k: 0.0 for k in robot.payload_links})


def make_logs(name: str, seeds: range, trips: int, start: str = "rest") -> list[Log]:
    """One log per seed: a random cycle per payload link (the rear's first dig 5 s later)."""
    robot = robot_of(name)
    runs = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        cycles = tuple(
            draw_cycle(rng, trips, STARTS[start] + FIRST_HAUL_S + 5.0 * j, 100 * seed + j)
            for j in range(len(robot.payload_links))
        )
        end = max(c.schedule.times[-1] for c in cycles) + 0.25 * HAUL_S
        runs.append(Run(cycles, end))
    return run_batch(robot, runs, seeds[0], start)


def constant_logs(name: str, seeds: range, kg: float, duration: float) -> list[Log]:
    """Runs at constant payload (no interval): for false changes."""
    robot = robot_of(name)
    P = len(robot.payload_links)
    hold = Cycle(PayloadSchedule(((0.0, kg),)), Excavation(), ())
    runs = [Run((hold,) * P, duration) for _ in seeds]
    return run_batch(robot, runs, 1000 + seeds[0])


def replay(log: Log, robot: RobotModel, flagged: bool, settings: TrackerSettings | None = None):  # type: ignore[no-untyped-def]
    return track_log(log, robot, excavating=log.excavating if flagged else None, settings=settings)


def _route_line(route: str, rr: list) -> str:  # type: ignore[type-arg]
    rec = np.concatenate([r[0] for r in rr])
    false, missed = sum(r[1][0] for r in rr), sum(r[1][1] for r in rr)
    led = [r[2] for r in rr]
    z = np.concatenate([x.z for x in led]) if any(x.z for x in led) else np.zeros(0)
    matched = sum(x.matched for x in led)
    return (
        f"{route}: recovery worst {rec.max():.2f} s, median {np.median(rec):.2f} s, "
        f"> 4 s: {(rec > 4).sum()}/{rec.size}; false changes {false}, missed {missed}; "
        f"trips {matched}/{sum(x.true_trips for x in led)} matched, "
        f"{sum(x.spurious for x in led)} spurious, {sum(x.uncertain for x in led)} uncertain, "
        f"worst {max(x.worst_pct for x in led):.3f} %, within 3σ "
        f"{sum(x.within_3sigma for x in led)}/{matched} (worst z {z.max() if z.size else 0:.2f}); "
        f"cold start worst {max(r[3] for r in rr):.2f} s"
    )


def prior_effect(name: str, seeds: range) -> str:
    """The payload's error at the end of the first haul, with and without the URDF prior,
    on the true URDF and on one with a 10 % heavier arm (the logs are the true robot's)."""
    logs = make_logs(name, seeds, 1)
    out = []
    for scale in (1.0, 1.1):
        robot = robot_of(name, scale)
        for prior in (True, False):
            errs, colds = [], []
            for log in logs:
                track = replay(log, robot, True, TrackerSettings(prior=prior))
                end = min(c.excavation.intervals[0][0] for c in log.cycles)
                i = np.flatnonzero(track.t < end)[-1]
                errs.append(1e3 * np.nanmax(np.abs(track.kg[i] - log.m_true[0])))
                colds.append(cold_start(track, log, STARTS["rest"]))
            out.append(
                f"arm x{scale:.1f}, prior {'on ' if prior else 'off'}: first-haul error worst "
                f"{max(errs):.1f} g, mean {np.mean(errs):.1f} g; cold start worst "
                f"{max(colds):.2f} s"
            )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 seed: 2 trips, 1 constant run")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--trips", type=int, default=5)
    ap.add_argument("--robot", default="rassor", choices=["rassor", "rassor_full"])
    ap.add_argument("--no-prior-figure", action="store_true")
    args = ap.parse_args(argv)
    seeds, trips = (1, 2) if args.quick else (args.seeds, args.trips)
    n_const, n_prior = (1, 1) if args.quick else (5, 10)
    robot = robot_of(args.robot)
    rows: dict[str, list] = {"flags": [], "detect": []}  # type: ignore[type-arg]
    start = time.perf_counter()
    for seed, log in enumerate(make_logs(args.robot, range(seeds), trips)):
        for route in rows:
            track = replay(log, robot, route == "flags")
            rows[route].append(
                (recovery_times(track, log), change_counts(track, log), ledger(track, log),
                 cold_start(track, log, STARTS["rest"]))
            )  # fmt: skip
        print(f"seed {seed} done ({time.perf_counter() - start:.0f} s)", flush=True)
    for route, rr in rows.items():
        print(_route_line(route, rr))
    for kg in (0.0, 2.5)[-n_const:]:
        false = 0
        for log in constant_logs(args.robot, range(n_const), kg, 120.0):
            false += sum(map(len, replay(log, robot, False).changes_s))
        print(f"constant {kg} kg, 120 s x {n_const}: {false} false changes", flush=True)
    if not args.no_prior_figure:
        print(prior_effect(args.robot, range(n_prior)))
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
