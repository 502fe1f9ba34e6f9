"""Velocity estimates for estimation and the velocity-free ICL formulation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rassor_pin.estimation import payload
from rassor_pin.estimation.restack import hann_kernels, is_quantized, rebuild_stack
from rassor_pin.estimation.smoothing import FixedLagSmoother, smooth_log
from rassor_pin.sim.scenario import default_scenario, run_scenario
from rassor_pin.sim.simulation import SensorModel

H = 1e-3
SMOOTH_TOL = 1e-10
"""FixedLagSmoother vs smooth_log away from the ends (same kernel; rounding only)."""
NOISE_FREE_TOL_G = 0.2
"""Velocity-free formulation on exact data (measured 0.042 g: quadrature of the sums)."""
ENCODER_TOL_G = 10.0
"""8 s of a 12-bit run (measured 1.5 g, σ 1.8 g)."""


def test_fixed_lag_smoother_matches_offline() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(2000) * H
    q = np.column_stack([np.sin(t), np.cos(2 * t)]) + rng.normal(0, 1e-4, (t.size, 2))
    qs, dqs, name = smooth_log(t, q, lag_s=0.05)
    f = FixedLagSmoother(H, lag_s=0.05)
    qo, vo = np.zeros(2), np.zeros(2)
    for k in range(t.size):
        f.push(q[k])
        if f.state_into(qo, vo):
            j = k - f.half
            assert np.abs(qo - qs[j]).max() < SMOOTH_TOL, f"{j=} {qo=} {qs[j]=}"
            assert np.abs(vo - dqs[j]).max() < SMOOTH_TOL * 1e3, f"{j=} {vo=} {dqs[j]=}"
    assert f.lag == pytest.approx(0.05) and "Savitzky" in name


def test_hann_kernels_and_quantization() -> None:
    W, D = hann_kernels(400, H)
    assert W.sum() == pytest.approx(0.2, rel=1e-12) and abs(D.sum()) < 1e-12
    q = np.round(np.cumsum(np.full((100, 2), 1e-3), axis=0) / 0.0015) * 0.0015
    assert is_quantized(q)
    assert not is_quantized(q + np.random.default_rng(0).normal(0, 1e-5, q.shape))


def test_velocity_free_formulation_exact_without_noise() -> None:
    sc = default_scenario()
    sc = dataclasses.replace(sc, run=dataclasses.replace(sc.run, duration=6.0))
    res = run_scenario(sc)
    st = rebuild_stack(res, offsets=True, drift=False, velocity="integrated")
    e = payload.physical(None, res.robot.constants, stack=st)
    err_g = 1e3 * (e.kg - res.robot.m_reg)
    assert abs(err_g) < NOISE_FREE_TOL_G, f"{err_g=}"


def test_encoder_run_within_its_sigma() -> None:
    sc = default_scenario()
    sens = SensorModel(tau_noise_std=0.01, encoder_counts_per_rev=4096, seed=11)
    sc = dataclasses.replace(sc, sensors=sens, run=dataclasses.replace(sc.run, duration=8.0))
    res = run_scenario(sc)
    st = rebuild_stack(res, offsets=True, drift=True, online=True)
    e = payload.physical(None, res.robot.constants, stack=st)
    err_g = 1e3 * (e.kg - res.robot.m_reg)
    assert abs(err_g) < 3 * 1e3 * e.std_kg and abs(err_g) < ENCODER_TOL_G, f"{err_g=} {e.std_kg=}"
