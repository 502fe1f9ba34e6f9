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
