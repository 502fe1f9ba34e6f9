"""The paper's own simulation ([run] sampling = "continuous", rassor_pin.sim.continuous)
reproduces the independent re-implementation's figure: eq. (17) with the paper's stack policy,
5.95 g RMS after 7 s at 5.5 kHz of stack data (and the paper's 4.9 g near 5.65 kHz)."""

from __future__ import annotations

import pytest

from rassor_pin.sim.scenario import parse_scenario, run_scenario
from rassor_pin.sim.summary import summarize

PAPER_RATE_HZ = 5500.0
EQ17_RMS_G = 5.95
"""The independent re-implementation's eq. (17) RMS after 7 s at 5.5 kHz [g]."""
EQ17_TOL_G = 0.05
"""Two implementations of the same ODE with RK4 at the data rate; measured 5.949 g here."""


@pytest.fixture(scope="module")
def paper_run():
    sc = parse_scenario(
        {"gains": {"policy": "paper"}, "run": {"sampling": "continuous", "rate": PAPER_RATE_HZ}}
    )
    return run_scenario(sc)


def test_continuous_paper_policy_reproduces_the_reimplementation(paper_run):
    s = summarize(paper_run)
    assert s.eq17_rms_after_7s_g is not None
    assert abs(s.eq17_rms_after_7s_g - EQ17_RMS_G) < EQ17_TOL_G, f"{s.eq17_rms_after_7s_g=}"
    # eq. (19): the first point is the window ending one period after Δt, every sample after
    n = round(paper_run.t[-1] * PAPER_RATE_HZ) + 1
    assert paper_run.stack_points == n - round(0.2 * PAPER_RATE_HZ) - 1


def test_continuous_refuses_what_it_does_not_model():
    from rassor_pin.exceptions import ScenarioError

    sc = parse_scenario({"run": {"sampling": "continuous"}, "sensors": {"tau_noise_std": 0.01}})
    with pytest.raises(ScenarioError, match="perfect sensors"):
        run_scenario(sc)
