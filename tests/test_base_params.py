"""Base parameters of any URDF (rassor_pin.dynamics.parameterization.base_parameterization,
plain and gravity-split): counts against an independent SVD rank and analytic counts, torques
reproduced for any inertias, the classical regrouping, θ of the paper as a map of them, the
payload links' parameters, the CLI and bad input."""

from __future__ import annotations

import dataclasses
import io
import json
import warnings

import numpy as np
import pinocchio as pin
import pytest
import urdf_factory as uf
import yourdfpy
from random_robots import random_urdf

from rassor_pin.cli import main
from rassor_pin.dynamics.parameterization import (
    RANK_RTOL,
    base_parameterization,
    embedding,
    paper_parameterization,
    random_states,
)
from rassor_pin.exceptions import JointStructureError, NonPhysicalParameterError, UrdfError
from rassor_pin.model.files import example_robot_urdf, urdf_path
from rassor_pin.model.inertia import inertia_from_parameters, transform_parameters
from rassor_pin.model.loading import EARTH_GRAVITY, LUNAR_GRAVITY, load_model

TOL_TORQUE = 3e-14
"""Relative |Y_π π − Y_π E K π| on fresh states (measured ≤ 4.4e-15)."""
TOL_MAP = 5e-15
"""Absolute error of the θ ↔ θ_b map and of combination coefficients (coefficients O(1);
measured ≤ 8.4e-16)."""
ROUNDING_FLOOR = 1e-14
"""|R_jj| / |R_00| of a dependent column (measured ≤ 1.5e-15)."""

UR5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")

SHIPPED = [
    # name, gravity, base count, (split inertial count, split gravity count)
    ("rassor.urdf", LUNAR_GRAVITY, 6, (4, 4)),
    ("rassor_drum.urdf", LUNAR_GRAVITY, 6, (4, 4)),
    ("excavator_3dof.urdf", EARTH_GRAVITY, 9, (7, 6)),
    ("rassor_full.urdf", LUNAR_GRAVITY, 12, (8, 8)),
    (UR5, 9.81, None, None),  # example-robot-data's UR5: the SVD rank only
]
RANDOM = [
    ((0, 1, 2), (), 7 * 3 - 4),  # general 3R chain with gravity: 7n − 4
    ((0, 1, 2, 3), (), 7 * 4 - 4),
    ((0, 1, 1, 3), (), None),  # a tree
    ((0, 1, 2, 3), (2,), None),  # a prismatic joint
    ((0, 1, 2), (1,), None),  # a prismatic first joint
]


def svd_rank(W: np.ndarray) -> int:
    """Rank by SVD, NumPy's default tolerance (σ_max · max(m, n) · ε), unscaled columns."""
    return int(np.linalg.matrix_rank(W))


def stacks(robot, seed: int, n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """(inertial, gravity) stacks Y_π(q, q̇, q̈) − Y_π(q, 0, 0) and Y_π(q, 0, 0) on random
    states (q within ±π, ±0.5 m for prismatic joints; q̇, q̈ within ±1), straight from
    Pinocchio."""
    rng = np.random.default_rng(seed)
    span = np.array([0.5 if t == "prismatic" else np.pi for t in robot.joint_types])
    m, d = robot.model, robot.model.createData()
    z = np.zeros(robot.nv)
    Wi, Wg = [], []
    for _ in range(n):
        c = robot.config(robot.q_offset + span * rng.uniform(-1, 1, robot.nv))
        v, a = rng.uniform(-1, 1, (2, robot.nv))
        Yg = np.array(pin.computeJointTorqueRegressor(m, d, c, z, z))
        Wi.append(np.array(pin.computeJointTorqueRegressor(m, d, c, v, a)) - Yg)
        Wg.append(Yg)
    return np.vstack(Wi), np.vstack(Wg)


def split_counts(split) -> tuple[int, int]:
    """(inertial, gravity) rigid columns of a split parameterization."""
    names = split.names[: split.n_rigid]
    n_g = sum(name.endswith("@g") for name in names)
    return split.n_rigid - n_g, n_g


def load(name, g=LUNAR_GRAVITY, **kwargs):
    return load_model(name, g, with_geometry=False, **kwargs)


@pytest.mark.parametrize(
    ("name", "g", "expected", "expected_split"),
    SHIPPED,
    ids=["rassor", "rassor_drum", "excavator_3dof", "rassor_full", "ur5"],
)
def test_shipped_counts_match_svd_rank(name, g: float, expected, expected_split) -> None:
    robot = load(name, g, payload_links=[] if name == UR5 else None)
    base = base_parameterization(robot)
    Wi, Wg = stacks(robot, seed=123)
    rank = svd_rank(Wi + Wg)
    assert base.n_rigid == rank, f"{name=} {base.n_rigid=} {rank=}"
    if expected is not None:
        assert rank == expected
    assert base.n == base.n_rigid + 2 * robot.nv
    r = base.n_rigid
    assert base.rank_diagonal[r - 1] > 1e3 * RANK_RTOL, f"{base.rank_diagonal[r - 1]=}"
    if r < base.rank_diagonal.size:
        assert base.rank_diagonal[r] < ROUNDING_FLOOR, f"{base.rank_diagonal[r]=}"
    split = base_parameterization(robot, split=True)
    ranks = (svd_rank(Wi), svd_rank(Wg))
    assert split_counts(split) == ranks, f"{name=} split {split_counts(split)} vs SVD {ranks}"
    if expected_split is not None:
        assert ranks == expected_split
    genuine = split.rank_diagonal > ROUNDING_FLOOR
    assert np.count_nonzero(genuine) == split.n_rigid
    assert np.all(split.rank_diagonal[genuine] > 1e3 * RANK_RTOL)


@pytest.mark.parametrize(("parents", "prismatic", "analytic"), RANDOM)
@pytest.mark.parametrize("seed", [0, 1])
def test_random_robots_counts_and_torques(parents, prismatic, analytic, seed: int) -> None:
    robot = load_model(
        urdf_string=random_urdf(parents, seed, prismatic=prismatic),
        gravity=9.81,
        with_geometry=False,
    )
    base = base_parameterization(robot)
    split = base_parameterization(robot, split=True)
    Wi, Wg = stacks(robot, seed=1000 + seed)
    W = Wi + Wg
    assert base.n_rigid == svd_rank(W), f"{parents=} {prismatic=} {seed=}"
    assert split_counts(split) == (svd_rank(Wi), svd_rank(Wg)), f"{parents=} {prismatic=}"
    if analytic is not None:
        assert base.n_rigid == analytic
    # Any inertias, not only the URDF's: Y_π π = Y_π E K π (and part by part when split).
    rng = np.random.default_rng(seed)
    for pi in (robot.pi, rng.normal(size=robot.pi.size)):
        tau = W @ pi
        err = np.abs(tau - W @ base.B_inertial @ (base.K @ pi)).max() / np.abs(tau).max()
        assert err < TOL_TORQUE, f"{err=}"
        tau_split = Wi @ split.B_inertial @ (split.K @ pi) + Wg @ split.B_gravity @ (split.K @ pi)
        err = np.abs(tau - tau_split).max() / np.abs(tau).max()
        assert err < TOL_TORQUE, f"split: {err=}"


@pytest.mark.parametrize("seed", [0, 1])
def test_continuous_joints_counts_and_torques(seed: int) -> None:
    """A tree with two continuous joints (nq = N + 2) and payload links: counts against the
    SVD rank, torques for any inertias."""
    robot = load_model(
        urdf_string=random_urdf((0, 1, 1, 3), seed, continuous=(1, 3), payload_on=(2, 4)),
        gravity=9.81,
        with_geometry=False,
    )
    assert robot.model.nq == robot.nv + 2
    base = base_parameterization(robot)
    split = base_parameterization(robot, split=True)
    Wi, Wg = stacks(robot, seed=2000 + seed)
    W = Wi + Wg
    assert base.n_rigid == svd_rank(W)
    assert split_counts(split) == (svd_rank(Wi), svd_rank(Wg))
    pi = np.random.default_rng(seed).normal(size=robot.pi.size)
    err = np.abs(W @ pi - W @ base.B_inertial @ (base.K @ pi)).max() / np.abs(W @ pi).max()
    assert err < TOL_TORQUE, f"{err=}"


def test_structure_of_k_and_e() -> None:
    robot = load_model(urdf_string=random_urdf((0, 1, 2, 3), 5), gravity=9.81, with_geometry=False)
    base = base_parameterization(robot)
    E = base.B_inertial
    np.testing.assert_array_equal(base.B_gravity, E)
    np.testing.assert_array_equal(base.K @ E, np.eye(base.n_rigid))
    # Classical regrouping: a dependent parameter only feeds earlier independent ones.
    independent = [int(np.flatnonzero(E[:, c])[0]) for c in range(base.n_rigid)]
    assert independent == sorted(independent)
    for i, k in enumerate(independent):
        assert not np.any(base.K[i, :k]), f"{i=} {k=}"
    theta = base.theta_of(robot)
    assert theta.size == base.n_rigid + 2 * robot.nv == base.n
    np.testing.assert_array_equal(theta[base.n_rigid :][: robot.nv], robot.model.damping)
    np.testing.assert_array_equal(theta[base.n_rigid + robot.nv :], robot.model.friction)
    split = base_parameterization(robot, split=True)
    r_in, r_g = split_counts(split)
    np.testing.assert_array_equal(split.K[:r_in] @ split.B_inertial[:, :r_in], np.eye(r_in))
    np.testing.assert_array_equal(split.K[r_in:] @ split.B_gravity[:, r_in:], np.eye(r_g))
    assert not np.any(split.B_inertial[:, r_in:]) and not np.any(split.B_gravity[:, :r_in])


def test_rassor_analytic_combinations() -> None:
    """Planar 2R arm under gravity: MX1R = mx1 + a1 m2, ZZ1R = Iyy1 + a1² m2, MZ1, MX2, MZ2,
    ZZ2 (joint axes along −y, arm along x)."""
    base = base_parameterization(load("rassor.urdf"))
    a1 = 0.3
    expected = {
        "arm.mx": {("arm", "mx"): 1.0, ("drum", "m"): a1},
        "arm.mz": {("arm", "mz"): 1.0},
        "arm.Iyy": {("arm", "Iyy"): 1.0, ("drum", "m"): a1 * a1},
        "drum.mx": {("drum", "mx"): 1.0},
        "drum.mz": {("drum", "mz"): 1.0},
        "drum.Iyy": {("drum", "Iyy"): 1.0},
    }
    assert base.names[:6] == tuple(expected)
    assert base.names[6:] == ("fv1", "fv2", "fs1", "fs2")
    assert base.units == (
        "kg*m",
        "kg*m",
        "kg*m^2",
        "kg*m",
        "kg*m",
        "kg*m^2",
        "N*m*s/rad",
        "N*m*s/rad",
        "N*m",
        "N*m",
    )
    for i, want in enumerate(expected.values()):
        got = {(link, p): c for link, p, c in base.combination(i)}
        assert got.keys() == want.keys(), f"{i=} {got=}"
        for key, c in want.items():
            assert abs(got[key] - c) < TOL_MAP, f"{key=} {got[key]=} {c=}"
    assert base.combination(6) == [("arm", "fv", 1.0)]
    assert base.combination(9) == [("drum", "fs", 1.0)]


def test_zero_gravity_drops_the_gravity_only_moments() -> None:
    """Without gravity a planar 2R arm has 4 base parameters: ZZ1R, MX2, MZ2, ZZ2 — the
    inertial half of the split base parameters, and the base parameters of the same arm with
    g = 0 (a model copy: load_model refuses g = 0)."""
    robot = load("rassor.urdf")
    split = base_parameterization(robot, split=True)
    zero_g = ("arm.Iyy", "drum.mx", "drum.mz", "drum.Iyy")
    assert split.names[:4] == zero_g
    assert split.names[4:8] == ("arm.mx@g", "arm.mz@g", "drum.mx@g", "drum.mz@g")
    model = robot.model.copy()
    model.gravity = pin.Motion.Zero()
    weightless = dataclasses.replace(robot, model=model)
    base = base_parameterization(weightless)
    assert base.n_rigid == 4
    assert base.names[:4] == zero_g
    np.testing.assert_allclose(base.K, split.K[:4], rtol=0, atol=TOL_MAP)


@pytest.mark.parametrize("name", ["rassor.urdf", "rassor_drum.urdf"])
def test_paper_theta_is_a_map_of_the_base_parameters(name: str) -> None:
    """docs/base-parameters.md: p1 = ZZ1R + ZZ2, p2 = ZZ2, p3 = a1 MX2, G1 = g MX1R, G2 = g MX2;
    MZ1, MZ2 (the off-axis sine terms) do not enter θ. The same map from the split base
    parameters (gravity columns @g), and it inverts embedding(paper, split)."""
    g = LUNAR_GRAVITY
    robot = load(name, g)
    view = robot.require_paper()
    base = base_parameterization(robot)
    a1 = view.constants.a1
    # columns: arm.mx, arm.mz, arm.Iyy, drum.mx, drum.mz, drum.Iyy
    T = np.array(
        [
            [0, 0, 1, 0, 0, 1],
            [0, 0, 0, 0, 0, 1],
            [0, 0, 0, a1, 0, 0],
            [g, 0, 0, 0, 0, 0],
            [0, 0, 0, g, 0, 0],
        ],
        dtype=float,
    )
    assert base.names[:6] == ("arm.mx", "arm.mz", "arm.Iyy", "drum.mx", "drum.mz", "drum.Iyy")
    err = np.abs(view.K - T @ base.K).max()
    assert err < TOL_MAP * g, f"{err=}"
    theta_b = base.theta_of(robot)
    np.testing.assert_allclose(view.theta[:5], T @ theta_b[:6], rtol=1e-14)
    np.testing.assert_allclose(view.theta[5:], theta_b[6:], rtol=0)
    # split columns: arm.Iyy, drum.mx, drum.mz, drum.Iyy, arm.mx@g, arm.mz@g, drum.mx@g, drum.mz@g
    split = base_parameterization(robot, split=True)
    Ts = np.array(
        [
            [1, 0, 0, 1, 0, 0, 0, 0],
            [0, 0, 0, 1, 0, 0, 0, 0],
            [0, a1, 0, 0, 0, 0, 0, 0],
            [0, 0, 0, 0, g, 0, 0, 0],
            [0, 0, 0, 0, 0, 0, g, 0],
        ],
        dtype=float,
    )
    err = np.abs(view.K - Ts @ split.K).max()
    assert err < TOL_MAP * g, f"split: {err=}"
    np.testing.assert_allclose(view.theta[:5], Ts @ split.theta_of(robot)[:8], rtol=1e-14)
    V = embedding(paper_parameterization(robot), split)
    np.testing.assert_allclose(Ts @ V[:8, :5], np.eye(5), rtol=0, atol=TOL_MAP * g)


def test_rassor_full_arms_have_table1_theta() -> None:
    """Each arm of rassor_full.urdf maps onto the paper's Table 1 θ."""
    g = LUNAR_GRAVITY
    robot = load("rassor_full.urdf", g)
    base = base_parameterization(robot)
    th = dict(zip(base.names, base.theta_of(robot), strict=True))
    a1 = 0.3
    for side in ("front", "rear"):
        arm, drum = f"{side}_arm", f"{side}_drum"
        theta = [
            th[f"{arm}.Iyy"] + th[f"{drum}.Iyy"],
            th[f"{drum}.Iyy"],
            a1 * th[f"{drum}.mx"],
            g * th[f"{arm}.mx"],
            g * th[f"{drum}.mx"],
        ]
        np.testing.assert_allclose(
            theta,
            [uf.TABLE_1[n] for n in ("p1", "p2", "p3", "G1", "G2")],
            rtol=1e-12,
            err_msg=side,
        )
        assert th[f"{arm}.mz"] == th[f"{drum}.mz"] == 0.0


def test_transform_parameters_matches_pinocchio() -> None:
    rng = np.random.default_rng(2)
    for _ in range(5):
        M = pin.SE3.Random()
        inertia = pin.Inertia.Random()
        ref = np.array(M.act(inertia).toDynamicParameters())
        got = transform_parameters(M, np.array(inertia.toDynamicParameters()))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    # Linear, so non-physical parameters map too.
    p1, p2 = rng.normal(size=10), rng.normal(size=10)
    M = pin.SE3.Random()
    np.testing.assert_allclose(
        transform_parameters(M, p1 + 2 * p2),
        transform_parameters(M, p1) + 2 * transform_parameters(M, p2),
        atol=1e-12,
    )
    assert inertia_from_parameters(np.zeros(10)).mass == 0.0


def _urdf_link_parameters(link) -> np.ndarray:
    """A yourdfpy link's 10 parameters in its own frame, from the file's numbers."""
    inertial = link.inertial
    T = inertial.origin
    R, c = T[:3, :3], T[:3, 3]
    I_c = R @ inertial.inertia @ R.T
    inertia = pin.Inertia(float(inertial.mass), c, I_c)
    return np.array(inertia.toDynamicParameters())


def test_payload_and_body_links_add_up_to_pinocchio_bodies() -> None:
    """The URDF links' own parameters (read by yourdfpy), moved to their joints' frames, sum
    to Pinocchio's π: each body's own link (its frame is the joint's) plus its payload links
    (placement and nominal of robot.payloads)."""
    text = random_urdf((0, 1, 2), 4, payload_on=(2, 3))
    robot = load_model(
        urdf_string=text,
        gravity=EARTH_GRAVITY,
        with_geometry=False,
        payload_links=["payload2", "payload3"],
    )
    u = yourdfpy.URDF.load(io.BytesIO(text.encode()), build_scene_graph=False, load_meshes=False)
    links = {lk.name: lk for lk in u.robot.links}
    total = np.zeros_like(robot.pi)
    for body, link in enumerate(robot.body_links):
        total[10 * body : 10 * body + 10] += _urdf_link_parameters(links[link])
    for name, body in (("payload2", 2), ("payload3", 3)):
        p = robot.payload(name)
        assert p.body == body and p.mass == pytest.approx(float(links[name].inertial.mass))
        np.testing.assert_allclose(p.nominal, _urdf_link_parameters(links[name]), atol=1e-12)
        joint = uf.joint(u, f"{name}_joint")
        np.testing.assert_allclose(p.placement.homogeneous, joint.origin, atol=1e-12)
        s = 10 * (body - 1)
        total[s : s + 10] += transform_parameters(p.placement, p.nominal)
        np.testing.assert_allclose(
            p.body_parameters(p.mass), transform_parameters(p.placement, p.nominal), atol=1e-12
        )
    np.testing.assert_allclose(total, robot.pi, rtol=1e-12, atol=1e-12)


def test_with_payload_masses_changes_only_that_link() -> None:
    robot = load("excavator_3dof.urdf", EARTH_GRAVITY)
    assert robot.payload_links == ("payload",)
    new = robot.with_payload_masses({"payload": 30.0})
    assert new.model.inertias[3].mass == pytest.approx(robot.model.inertias[3].mass - 30.0)
    np.testing.assert_array_equal(new.pi[:20], robot.pi[:20])
    half = robot.payload("payload").body_parameters(30.0)
    np.testing.assert_allclose(new.pi[20:], robot.pi[20:] - half, rtol=1e-12, atol=1e-12)
    assert new.payload_masses() == {"payload": 30.0}
    assert robot.payload("payload").mass == 60.0  # the original is untouched
    # the base parameters of the new robot are the old combinations of the new π
    base = base_parameterization(robot)
    np.testing.assert_allclose(
        base_parameterization(new).theta_of(new),
        base.values(new.pi, new.model.damping, new.model.friction),
        rtol=1e-12,
        atol=1e-12,
    )


def test_random_states_within_limits() -> None:
    """random_states: joint coordinates within the limits (within ±π for continuous joints),
    no numerical warnings for unbounded joints."""
    from random_robots import load_random

    robot = load_random("tree4_continuous")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q, v, a = random_states(robot, 50, np.random.default_rng(0))
    assert q.shape == v.shape == a.shape == (50, robot.nv)
    lo, hi = robot.position_limits
    assert np.all((q >= lo) & (q <= hi))
    assert np.all(np.abs(q[:, [0, 2]]) <= np.pi)
    assert np.all(np.abs(v) <= 1) and np.all(np.abs(a) <= 1)


# --- other joints and bad input -----------------------------------------------------------

_ONE_JOINT = """<robot name="r"><link name="a"/>
<joint name="j" type="{kind}"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0"
izz="1"/></inertial></link></robot>"""


def test_continuous_joint_has_base_parameters() -> None:
    """A continuous joint (nq = 2) about the vertical: one base parameter, b.Izz (gravity does
    no work), as the SVD rank says."""
    robot = load_model(urdf_string=_ONE_JOINT.format(kind="continuous"), with_geometry=False)
    assert robot.joint_types == ("continuous",) and robot.model.nq == 2
    base = base_parameterization(robot)
    Wi, Wg = stacks(robot, seed=3)
    assert base.n_rigid == svd_rank(Wi + Wg) == 1
    assert base.names == ("b.Izz", "fv1", "fs1")
    assert base.theta_of(robot)[0] == pytest.approx(1.0)


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_are_refused_clearly(kind) -> None:
    with pytest.raises(JointStructureError, match=rf"'{kind}'.*fixed-base") as info:
        load_model(urdf_string=_ONE_JOINT.format(kind=kind), with_geometry=False)
    assert info.value.joints == ("j",)


@pytest.mark.parametrize("g", [0.0, -1.0, float("nan"), (0.0, 1.0)])
def test_bad_gravity(g) -> None:
    with pytest.raises(NonPhysicalParameterError, match="gravity"):
        load_model(urdf_path("rassor.urdf"), g)


def test_unknown_payload_link_names_the_links() -> None:
    with pytest.raises(UrdfError, match=r"no link named 'bucket'.*regolith"):
        load("rassor.urdf", payload_links=["bucket"])
    with pytest.raises(UrdfError, match="fixed to the world"):
        load("rassor.urdf", payload_links=["base_link"])
    with pytest.raises(UrdfError, match=r"'bucket' is not a payload link.*regolith"):
        load("rassor.urdf").payload("bucket")


# --- CLI ----------------------------------------------------------------------------------


def test_cli_json(capsys) -> None:
    path = urdf_path("excavator_3dof.urdf")
    assert main(["base-params", "--urdf", str(path), "--gravity", "9.80665", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "base" and out["gravity_m_s2"] == 9.80665
    assert out["n_base_rigid"] == 9 and out["n_friction"] == 6
    first = out["base_parameters"][0]
    assert first["name"] == "boom.mx"
    terms = {(t["link"], t["name"]): t["coefficient"] for t in first["combination"]}
    assert terms.keys() == {("boom", "mx"), ("stick", "m"), ("bucket", "m")}
    assert terms[("stick", "m")] == pytest.approx(1.8, abs=1e-12)
    assert len(out["base_parameters"]) == 15
    robot = load(path, 9.80665)
    base = base_parameterization(robot)
    values = [p["value"] for p in out["base_parameters"]]
    np.testing.assert_allclose(values, base.theta_of(robot), rtol=1e-14)


def test_cli_split_json(capsys) -> None:
    assert (
        main(
            [
                "base-params",
                "--urdf",
                "excavator_3dof.urdf",
                "--gravity",
                "9.80665",
                "--split",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == "split" and out["n_base_rigid"] == 13 and out["n_friction"] == 6
    names = [p["name"] for p in out["base_parameters"]]
    assert sum(n.endswith("@g") for n in names) == 6


def test_cli_text_and_error(capsys, tmp_path) -> None:
    assert main(["base-params"]) == 0
    text = capsys.readouterr().out
    assert "base parameters: 6 rigid (of 20 standard) + 4 friction" in text
    assert "arm.mx" in text and "0.3·drum.m" in text
    bad = tmp_path / "f.urdf"
    bad.write_text(_ONE_JOINT.format(kind="floating"))
    assert main(["base-params", "--urdf", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "floating" in err and str(bad) in err and "Traceback" not in err
    assert main(["base-params", "--payload-link", "bucket"]) == 2
    err = capsys.readouterr().err
    assert "no link named 'bucket'" in err and "Traceback" not in err
