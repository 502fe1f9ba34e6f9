"""Velocity estimates for estimation and the velocity-free ICL formulation, on the shipped
robots."""

from __future__ import annotations

import numpy as np
import pytest
import robot_logs as rl

from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.payload_model import PayloadModel
from rassor_pin.estimation.physical import physical_masses
from rassor_pin.estimation.smoothing import FixedLagSmoother, smooth_log
from rassor_pin.estimation.windows import hann_kernels, is_quantized, rebuild_stack
from rassor_pin.sim.sensors import SensorModel

H = 1e-3
SMOOTH_TOL = 1e-10
"""FixedLagSmoother vs smooth_log away from the ends (same kernel; rounding only)."""
NOISE_FREE_TOL_REL = 6e-5
"""Velocity-free formulation on exact data, relative to the mass (measured 8e-6 on the paper's
arm, 1e-5 on rassor_full, 2e-6 on the excavator: quadrature of the weighted sums)."""
ENCODER = SensorModel(tau_noise_std=0.01, encoder_counts_per_rev=4096, seed=11)
"""12-bit encoders and torque noise."""
ENCODER_SIGMAS = 3.0
"""An encoder run's mass within this many of its σ ..."""
ENCODER_TOL_KG = {"rassor": 0.010, "rassor_full": 0.060, "excavator_3dof": 0.12}
"""... and within this many kg (measured 0.14 g, σ 3.5 g on the paper's 10 s; 17 g, σ 33 g on
rassor_full's 6 s of a faster trajectory; 23 g on the excavator's with its bucket joint's
columns fixed)."""


def _masses(name: str, sensors: SensorModel, **kw) -> dict:  # type: ignore[no-untyped-def]
    res = rl.run(name, sensors)
    model = PayloadModel(Regressor(res.robot, res.param))
    return physical_masses(model, rebuild_stack(res, **kw))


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
    assert is_quantized(rl.run("rassor", ENCODER).q_meas)


@pytest.mark.parametrize("name", rl.NAMES)
def test_velocity_free_formulation_exact_without_noise(name: str) -> None:
    est = _masses(name, SensorModel(), offsets=True, drift=False, velocity="integrated")
    for link, m in rl.robot(name).payload_masses().items():
        assert est[link].identifiable and abs(est[link].kg - m) < NOISE_FREE_TOL_REL * m, est


@pytest.mark.parametrize(
    "name",
    [
        "rassor",
        "rassor_full",
        pytest.param(
            "excavator_3dof",
            marks=pytest.mark.xfail(
                strict=True,
                reason="the bucket joint never leaves the velocity-free dead band, so its "
                "friction and offset columns are unexcited and fit_physical refuses the whole "
                "stack (the mass is determined: 59.98 kg with those columns fixed)",
            ),
        ),
    ],
)
def test_encoder_run_within_its_sigma(name: str) -> None:
    est = _masses(name, ENCODER, offsets=True, drift=True, online=True)
    for link, m in rl.robot(name).payload_masses().items():
        e = est[link]
        assert e.identifiable, e
        assert abs(e.kg - m) < ENCODER_SIGMAS * e.std_kg and abs(e.kg - m) < ENCODER_TOL_KG[name], e
