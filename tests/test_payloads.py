"""Payload fits in base coordinates: exact on noise-free rnea data (excavator, rassor_full,
random trees), the paper route's `physical` mass on the 2-joint RASSOR, the consistency
constraint, identifiability and bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from random_robots import random_urdf

from rassor_pin.dynamics.base_params import base_parameters, load_urdf, random_states
from rassor_pin.dynamics.general import GeneralRegressor
from rassor_pin.dynamics.regressor import Regressor
from rassor_pin.estimation.payload import StackData, physical
from rassor_pin.estimation.payloads import (
    BaseStack,
    PayloadModel,
    fit_payloads,
    pseudo_inertia,
)
from rassor_pin.exceptions import UrdfError
from rassor_pin.model.loading import EARTH_GRAVITY, LUNAR_GRAVITY, load_model, urdf_path

TOL_MASS = 1e-6
"""Relative mass error on noise-free data (the brief's bound; measured ≤ 1e-13)."""
TOL_SAME = 1e-9
"""Relative difference of the two routes' masses on noise-free data (measured ~1e-14)."""


def _truth(robot, masses):
    """The robot with each payload's mass changed, its inertia scaled along."""
    for link, mass in masses.items():
        phi = robot.link_inertials[link] * (mass / robot.link_inertials[link][0])
        robot = robot.with_link_parameters(link, phi)
    return robot


def _data(truth, n=200, seed=3):
    q, v, a = random_states(truth, n, np.random.default_rng(seed))
    m, d = truth.model, truth.model.createData()
    tau = np.array([pin.rnea(m, d, q[k], v[k], a[k]) for k in range(n)])
    tau += np.asarray(m.damping) * v + np.asarray(m.friction) * np.sign(v)
    return q, v, a, tau


def _stack(base, truth, noise=0.0, seed=3):
    q, v, a, tau = _data(truth, seed=seed)
    tau = tau + noise * np.random.default_rng(seed + 1).normal(size=tau.shape)
    return BaseStack.from_samples(GeneralRegressor(base).Y1_batch(q, v, a), tau)


@pytest.mark.parametrize(
    ("name", "g", "masses"),
    [
        ("excavator_3dof.urdf", EARTH_GRAVITY, {"payload": 45.0}),
        ("rassor_full.urdf", LUNAR_GRAVITY, {"front_regolith": 2.2, "rear_regolith": 1.4}),
        ("rassor_full.urdf", LUNAR_GRAVITY, {"front_regolith": 0.0, "rear_regolith": 4.5}),
    ],
)
def test_noise_free_masses_are_exact(name: str, g: float, masses: dict[str, float]) -> None:
    robot = load_urdf(urdf_path(name), g)
    base = base_parameters(robot)
    fit = fit_payloads(PayloadModel(base, list(masses)), _stack(base, _truth(robot, masses)))
    for link, mass in masses.items():
        est = fit.payloads[link]
        assert est.identifiable, est.reason
        assert abs(est.mass_kg - mass) <= TOL_MASS * max(mass, 1.0), f"{link=} {est.mass_kg=}"
        assert est.std_kg < TOL_MASS * max(mass, 1.0), f"{est.std_kg=}"
        assert est.nominal_kg == robot.link_inertials[link][0]


def test_random_tree_with_two_payloads() -> None:
    """Spatial joints see (almost) every parameter: exact masses even when the URDF's nominal
    values of the unseen directions are far off."""
    text = random_urdf((0, 1, 1, 3), 6, payload_on=(2, 4))
    robot = load_urdf(urdf_string=text, gravity=EARTH_GRAVITY)
    base = base_parameters(robot)
    truth = _truth(robot, {"payload2": 0.7, "payload4": 3.1})
    fit = fit_payloads(PayloadModel(base, ["payload2", "payload4"]), _stack(base, truth))
    for link, mass in (("payload2", 0.7), ("payload4", 3.1)):
        assert abs(fit.payloads[link].mass_kg - mass) <= TOL_MASS * mass, f"{link=}"


def test_raw_rows_and_stack_alone_agree() -> None:
    robot = load_urdf(urdf_path("excavator_3dof.urdf"), EARTH_GRAVITY)
    base = base_parameters(robot)
    st = _stack(base, _truth(robot, {"payload": 52.0}), noise=5.0)
    model = PayloadModel(base, ["payload"])
    with_rows = fit_payloads(model, st)
    alone = fit_payloads(model, {"S": st.S, "b": st.b, "points": st.points})
    assert with_rows.payloads["payload"].mass_kg == pytest.approx(
        alone.payloads["payload"].mass_kg, rel=1e-12
    )
    # Both σ describe the same fit; noise σ_τ = 5 N·m over 200 samples: a few 0.1 kg.
    for f in (with_rows, alone):
        est = f.payloads["payload"]
        assert 0 < est.std_kg < 2.0, f"{est.std_kg=}"
        assert abs(est.mass_kg - 52.0) < 4 * est.std_kg + 1e-9, f"{est.mass_kg=} {est.std_kg=}"


def test_known_friction_option() -> None:
    robot = load_urdf(urdf_path("excavator_3dof.urdf"), EARTH_GRAVITY)
    base = base_parameters(robot)
    model = PayloadModel(base, ["payload"], estimate_friction=False)
    assert model.n_unknowns == 10
    fit = fit_payloads(model, _stack(base, _truth(robot, {"payload": 20.0})))
    assert abs(fit.payloads["payload"].mass_kg - 20.0) <= TOL_MASS * 20.0


# --- the paper's 2-joint route ----------------------------------------------------------


@pytest.mark.parametrize("name", ["rassor.urdf", "rassor_drum.urdf"])
def test_same_mass_as_the_paper_route(name: str) -> None:
    """On the same samples: the paper's `physical` on a θ stack and this fit on a base
    stack give the same regolith mass (noise-free: equal; noisy: within the paper's σ)."""
    g = LUNAR_GRAVITY
    paper = load_model(urdf_path(name), g, with_geometry=False)
    truth = paper.with_regolith_mass(2.2)
    robot = load_urdf(urdf_path(name), g)
    base = base_parameters(robot)
    R, G = Regressor(paper), GeneralRegressor(base)
    q, v, a = random_states(robot, 300, np.random.default_rng(4))
    m, d = truth.model, truth.model.createData()
    tau = np.array([pin.rnea(m, d, q[k], v[k], a[k]) for k in range(len(q))])
    tau += np.asarray(m.damping) * v + np.asarray(m.friction) * np.sign(v)
    Yp = np.array([R.Y1(q[k], v[k], a[k]) for k in range(len(q))]).reshape(-1, 9)
    Yb = G.Y1_batch(q, v, a)
    for noise in (0.0, 0.02):
        t = tau + noise * np.random.default_rng(9).normal(size=tau.shape)
        ref = physical(None, paper.constants, stack=StackData(Yp.T @ Yp, Yp.T @ t.ravel(), 300))
        fit = fit_payloads(PayloadModel(base, ["regolith"]), BaseStack.from_samples(Yb, t))
        got = fit.payloads["regolith"]
        assert ref.identifiable and got.identifiable
        if noise == 0.0:
            assert abs(got.mass_kg - 2.2) < TOL_MASS * 2.2
            assert abs(got.mass_kg - ref.kg) < TOL_SAME * 2.2, f"{got.mass_kg=} {ref.kg=}"
        else:  # measured difference 2e-4 kg, the paper's σ 1.7e-3 / 2.8e-3 kg
            assert abs(got.mass_kg - ref.kg) < ref.std_kg, f"{got.mass_kg=} {ref.kg=}"


# --- constraint, identifiability, bad input ----------------------------------------------


def test_constraint_gives_a_consistent_payload_no_better_than_unconstrained() -> None:
    """Torque noise on a point-mass regolith pushes the unconstrained fit outside the
    physical set; the constrained fit is consistent and costs at least the unconstrained."""
    robot = load_urdf(urdf_path("rassor.urdf"), LUNAR_GRAVITY)
    base = base_parameters(robot)
    st = _stack(base, _truth(robot, {"regolith": 2.5}), noise=0.05)
    model = PayloadModel(base, ["regolith"])
    fit = fit_payloads(model, st)
    assert fit.constrained
    J = pseudo_inertia(fit.payloads["regolith"].params)
    assert np.linalg.eigvalsh(J)[0] >= -1e-9 * np.abs(J).max()

    def cost(theta):
        return float(theta @ st.S @ theta - 2 * st.b @ theta)

    H = model.A.T @ st.S @ model.A
    x_u = np.linalg.lstsq(H, model.A.T @ (st.b - st.S @ model.c), rcond=1e-12)[0]
    assert cost(fit.theta) >= cost(model.theta(x_u)) - 1e-12 * abs(cost(model.theta(x_u)))
    est = fit.payloads["regolith"]
    assert abs(est.mass_kg - 2.5) < 4 * est.std_kg, f"{est.mass_kg=} {est.std_kg=}"


def test_drum_torques_alone_do_not_identify_the_mass() -> None:
    """With only the drum joint's torque (at rest, many poses) the regolith's mass trades
    against its first moment (drum.mx = h_ex + h_x + 0.092 m); the arm joint's torque would
    weigh it (arm.mx = … + a1 m)."""
    robot = load_urdf(urdf_path("rassor.urdf"), LUNAR_GRAVITY)
    base = base_parameters(robot)
    G = GeneralRegressor(base)
    z = np.zeros(2)
    qs = np.random.default_rng(5).uniform(-1, 1, (20, 2))
    Y = np.array([G.Y1(q, z, z)[1] for q in qs])
    tau = np.array([G.rnea(q, z, z)[1] for q in qs])
    est = fit_payloads(PayloadModel(base, ["regolith"]), BaseStack.from_samples(Y, tau))
    reg = est.payloads["regolith"]
    assert not reg.identifiable and np.isnan(reg.mass_kg)
    assert "do not determine the mass of 'regolith'" in reg.reason
    both = BaseStack.from_samples(
        np.array([G.Y1(q, z, z) for q in qs]), np.array([G.rnea(q, z, z) for q in qs])
    )
    weighed = fit_payloads(PayloadModel(base, ["regolith"]), both).payloads["regolith"]
    assert weighed.identifiable and abs(weighed.mass_kg - 3.0) < TOL_MASS * 3.0


def test_empty_stack_is_not_identifiable() -> None:
    base = base_parameters(load_urdf(urdf_path("rassor.urdf")))
    p = base.n_base
    est = fit_payloads(PayloadModel(base, ["regolith"]), (np.zeros((p, p)), np.zeros(p), 0))
    assert not est.payloads["regolith"].identifiable


def test_bad_payload_input() -> None:
    base = base_parameters(load_urdf(urdf_path("rassor.urdf")))
    with pytest.raises(UrdfError, match="no link named 'soil'"):
        PayloadModel(base, ["soil"])
    with pytest.raises(UrdfError, match="no payload link"):
        PayloadModel(base, [])
    with pytest.raises(UrdfError, match="repeat"):
        PayloadModel(base, ["regolith", "regolith"])
    with pytest.raises(ValueError, match="10 base parameters"):
        fit_payloads(PayloadModel(base, ["regolith"]), (np.eye(9), np.zeros(9)))
