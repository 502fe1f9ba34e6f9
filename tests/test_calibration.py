"""The reported σ is calibrated: z = (m̂ − m) / σ within 1σ 68 ± 8 % of the time, within 2σ
95 ± 4 %, never beyond 4 — on overlapping windows of white torque noise (fast, the exact
linear-Gaussian case), and on closed-loop simulations with the standard sensor noise (slow)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from test_crb import BETA, PERIODS, SIGMA, model, period_rows

from rassor_pin.estimation import crb
from rassor_pin.estimation.physical import physical_masses
from rassor_pin.estimation.windows import offset_columns

WITHIN_1 = (0.60, 0.76)
WITHIN_2 = (0.91, 0.99)
"""The issue's bands: 68 ± 8 % and 95 ± 4 %."""
MAX_Z = 4.0
WINDOW = 20
"""Periods per window: consecutive windows share 19 of them (the ICL's overlap)."""


def zscores(rng: np.random.Generator, trials: int) -> np.ndarray:
    """z of the physical fit on windows of WINDOW periods ending at every period."""
    m = model()
    Ua = period_rows(rng)
    x = np.concatenate([m.theta(m.coordinates_of(m.robot)), BETA])
    c = np.concatenate([np.zeros((1, *Ua.shape[1:])), np.cumsum(Ua, axis=0)])
    ends = np.arange(WINDOW, PERIODS + 1)
    Ya = c[ends] - c[ends - WINDOW]
    S = np.einsum("kri,krj->ij", Ya, Ya)
    truth = float(m.robot.payload_masses()["regolith"])
    z = np.empty(trials)
    for i in range(trials):
        tau = Ua @ x + rng.normal(size=(PERIODS, 2)) * SIGMA
        ct = np.concatenate([np.zeros((1, 2)), np.cumsum(tau, axis=0)])
        T = ct[ends] - ct[ends - WINDOW]
        noise = crb.stack_noise(Ya, T, ends, np.ones(WINDOW), 1.0)
        b = np.einsum("kri,kr->i", Ya, T)
        stack = crb.NoisyStack(S, b, ends.size, offset_columns(2), noise=noise)
        est = physical_masses(m, stack)["regolith"]
        z[i] = (est.kg - truth) / est.std_kg
    return z


def assert_calibrated(z: np.ndarray) -> None:
    a = np.abs(z)
    assert WITHIN_1[0] <= np.mean(a < 1) <= WITHIN_1[1], np.mean(a < 1)
    assert WITHIN_2[0] <= np.mean(a < 2) <= WITHIN_2[1], np.mean(a < 2)
    assert a.max() < MAX_Z, a.max()


def test_sigma_of_overlapping_windows_is_calibrated() -> None:
    assert_calibrated(zscores(np.random.default_rng(21), 200))


@pytest.mark.slow
def test_sigma_of_noisy_simulations_is_calibrated() -> None:
    """40 closed-loop runs (10 s, σ_q 1e-4 rad, σ_q̇ 1e-3 rad/s, σ_τ 0.01 N·m) of the paper's
    arm through the summary's estimate (benchmarks/bench_calibration.py, condition "noise")."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_calibration.py"
    spec = importlib.util.spec_from_file_location("bench_calibration", path)
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    runs = [bench.run_one("noise", seed) for seed in range(40)]
    z = np.array([e / s for e, s, _ in runs if math.isfinite(s)])
    assert z.size == 40
    assert_calibrated(z)


SHORT_RUN = {"run.duration": 2.0, "sensors.seed": 3}
"""A 2 s run of the paper's start (its first 50 ms hold most of the mass's information)."""
ONE_PERIOD_GAIN = 0.6
"""σ on one-period windows over σ on Δt windows, exact rates: measured 0.45 on 10 s runs (the
Δt windows average the start-up transient away); 0.6 leaves room for the shorter run."""


@pytest.mark.parametrize("rates", ["exact", "noisy"])
def test_efficient_stack_picks_one_period_windows_only_on_exact_rates(rates: str) -> None:
    from rassor_pin.estimation.windows import efficient_stack, rebuild_stack
    from rassor_pin.sim.scenario import apply_overrides, default_scenario, run_scenario
    from rassor_pin.sim.summary import payload_model

    noise = {"sensors.tau_noise_std": 0.01}
    if rates == "noisy":
        noise |= {"sensors.q_noise_std": 1e-4, "sensors.dq_noise_std": 1e-3}
    res = run_scenario(apply_overrides(default_scenario(), {**SHORT_RUN, **noise}))
    model = payload_model(res)

    def std(**kw: object) -> float:
        st = rebuild_stack(res, drift=True, skip_stops=True, **kw)  # type: ignore[arg-type]
        return physical_masses(model, st)["regolith"].std_kg

    picked = physical_masses(model, efficient_stack(res, model, drift=True))["regolith"]
    one, full = std(window_s=1e-3), std()
    if rates == "exact":
        assert picked.std_kg == one and one < ONE_PERIOD_GAIN * full, (one, full)
    else:
        assert picked.std_kg == full and not one < full, (one, full)  # NaN: singular
    assert picked.crb_std_kg <= picked.std_kg
