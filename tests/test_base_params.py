"""Base parameters of any URDF: counts against an independent SVD rank and analytic counts,
torques reproduced for any inertias, the classical regrouping, θ of the paper as a map of
them, the CLI and bad input."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from random_robots import random_urdf

from rassor_pin.cli import main
from rassor_pin.dynamics.base_params import (
    RANK_RTOL,
    base_parameters,
    inertia_from_parameters,
    load_urdf,
    random_states,
    transform_parameters,
)
from rassor_pin.exceptions import JointStructureError, NonPhysicalParameterError, UrdfError
from rassor_pin.model.loading import EARTH_GRAVITY, LUNAR_GRAVITY, load_model, urdf_path

TOL_TORQUE = 3e-14
"""Relative |Y_π π − Y_b K π| on fresh states (measured ≤ 4.4e-15)."""
TOL_MAP = 5e-15
"""Absolute error of the θ ↔ θ_b map and of combination coefficients (coefficients O(1);
measured ≤ 8.4e-16)."""
ROUNDING_FLOOR = 1e-14
"""|R_jj| / |R_00| of a dependent column (measured ≤ 1.5e-15)."""

SHIPPED = [
    ("rassor.urdf", LUNAR_GRAVITY, 6),
    ("rassor_drum.urdf", LUNAR_GRAVITY, 6),
    ("excavator_3dof.urdf", EARTH_GRAVITY, 9),
    ("rassor_full.urdf", LUNAR_GRAVITY, 12),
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


def stack(robot, seed: int, n: int = 60) -> np.ndarray:
    q, v, a = random_states(robot, n, np.random.default_rng(seed))
    data = robot.model.createData()
    return np.vstack(
        [pin.computeJointTorqueRegressor(robot.model, data, q[k], v[k], a[k]) for k in range(n)]
    )


@pytest.mark.parametrize(("name", "g", "expected"), SHIPPED)
def test_shipped_counts_match_svd_rank(name: str, g: float, expected: int) -> None:
    robot = load_urdf(urdf_path(name), g)
    base = base_parameters(robot)
    rank = svd_rank(stack(robot, seed=123))
    assert base.n_base_rigid == rank == expected, f"{name=} {base.n_base_rigid=} {rank=}"
    assert base.n_friction == 2 * robot.nv
    r = base.n_base_rigid
    assert base.rank_diagonal[r - 1] > 1e3 * RANK_RTOL, f"{base.rank_diagonal[r - 1]=}"
    if r < base.rank_diagonal.size:
        assert base.rank_diagonal[r] < ROUNDING_FLOOR, f"{base.rank_diagonal[r]=}"


@pytest.mark.parametrize(("parents", "prismatic", "analytic"), RANDOM)
@pytest.mark.parametrize("seed", [0, 1])
def test_random_robots_counts_and_torques(parents, prismatic, analytic, seed: int) -> None:
    robot = load_urdf(urdf_string=random_urdf(parents, seed, prismatic=prismatic), gravity=9.81)
    base = base_parameters(robot)
    W = stack(robot, seed=1000 + seed)
    assert base.n_base_rigid == svd_rank(W), f"{parents=} {prismatic=} {seed=}"
    if analytic is not None:
        assert base.n_base_rigid == analytic
    # Any inertias, not only the URDF's: Y_π π = Y_π E K π.
    rng = np.random.default_rng(seed)
    for pi in (robot.pi, rng.normal(size=robot.pi.size)):
        tau = W @ pi
        err = np.abs(tau - W @ base.E @ (base.K @ pi)).max() / np.abs(tau).max()
        assert err < TOL_TORQUE, f"{err=}"


def test_structure_of_k_and_e() -> None:
    robot = load_urdf(urdf_string=random_urdf((0, 1, 2, 3), 5), gravity=9.81)
    base = base_parameters(robot)
    np.testing.assert_array_equal(base.K @ base.E, np.eye(base.n_base_rigid))
    # Classical regrouping: a dependent parameter only feeds earlier independent ones.
    for i, k in enumerate(base.independent):
        assert not np.any(base.K[i, :k]), f"{i=} {k=}"
    assert base.theta.size == base.n_base_rigid + 2 * robot.nv
    np.testing.assert_array_equal(base.theta[base.n_base_rigid :][: robot.nv], robot.model.damping)
    np.testing.assert_array_equal(base.theta[base.n_base_rigid + robot.nv :], robot.model.friction)


def test_rassor_analytic_combinations() -> None:
    """Planar 2R arm under gravity: MX1R = mx1 + a1 m2, ZZ1R = Iyy1 + a1² m2, MZ1, MX2, MZ2,
    ZZ2 (joint axes along −y, arm along x)."""
    base = base_parameters(load_urdf(urdf_path("rassor.urdf"), LUNAR_GRAVITY))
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
    for i, want in enumerate(expected.values()):
        got = {(link, p): c for link, p, c in base.combination(i)}
        assert got.keys() == want.keys(), f"{i=} {got=}"
        for key, c in want.items():
            assert abs(got[key] - c) < TOL_MAP, f"{key=} {got[key]=} {c=}"


def test_zero_gravity_drops_the_gravity_only_moments() -> None:
    """Without gravity a planar 2R arm has 4 base parameters: ZZ1R, MX2, MZ2, ZZ2."""
    base = base_parameters(load_urdf(urdf_path("rassor.urdf"), (0.0, 0.0, 0.0)))
    assert base.n_base_rigid == 4
    assert base.names[:4] == ("arm.Iyy", "drum.mx", "drum.mz", "drum.Iyy")


@pytest.mark.parametrize("name", ["rassor.urdf", "rassor_drum.urdf"])
def test_paper_theta_is_a_map_of_the_base_parameters(name: str) -> None:
    """docs/general-urdf.md: p1 = ZZ1R + ZZ2, p2 = ZZ2, p3 = a1 MX2, G1 = g MX1R, G2 = g MX2;
    MZ1, MZ2 (the off-axis sine terms) do not enter θ."""
    g = LUNAR_GRAVITY
    paper = load_model(urdf_path(name), g, with_geometry=False)
    base = base_parameters(load_urdf(urdf_path(name), g))
    a1 = paper.constants.a1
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
    err = np.abs(paper.K - T @ base.K).max()
    assert err < TOL_MAP * g, f"{err=}"
    np.testing.assert_allclose(paper.theta[:5], T @ base.theta[:6], rtol=1e-14)
    np.testing.assert_allclose(paper.theta[5:], base.theta[6:], rtol=0)


def test_rassor_full_arms_have_table1_theta() -> None:
    """Each arm of rassor_full.urdf maps onto the paper's Table 1 θ."""
    g = LUNAR_GRAVITY
    base = base_parameters(load_urdf(urdf_path("rassor_full.urdf"), g))
    th = dict(zip(base.names, base.theta, strict=True))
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
            theta, [1.237712, 0.067712, 0.2208, 6.435, 1.2144], rtol=1e-12, err_msg=side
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


def test_link_inertials_add_up_to_pinocchio_bodies() -> None:
    """The URDF links' own parameters, moved to their joints' frames, sum to Pinocchio's π."""
    robot = load_urdf(
        urdf_string=random_urdf((0, 1, 2), 4, payload_on=(2, 3)), gravity=EARTH_GRAVITY
    )
    total = np.zeros_like(robot.pi)
    for link in [*robot.body_links, "payload2", "payload3"]:
        body, placement = robot.link_frame(link)
        total[10 * body : 10 * body + 10] += transform_parameters(
            placement, robot.link_inertials[link]
        )
    np.testing.assert_allclose(total, robot.pi, rtol=1e-12, atol=1e-12)


def test_with_link_parameters_changes_only_that_link() -> None:
    robot = load_urdf(urdf_path("excavator_3dof.urdf"), EARTH_GRAVITY)
    phi = robot.link_inertials["payload"] * 0.5
    new = robot.with_link_parameters("payload", phi)
    assert new.model.inertias[3].mass == pytest.approx(robot.model.inertias[3].mass - 30.0)
    np.testing.assert_array_equal(new.pi[:20], robot.pi[:20])
    assert robot.link_inertials["payload"][0] == 60.0  # the original is untouched


# --- bad input ----------------------------------------------------------------------------

_ONE_JOINT = """<robot name="r"><link name="a"/>
<joint name="j" type="{kind}"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
<link name="b"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0"
izz="1"/></inertial></link></robot>"""


def test_continuous_joint_is_refused_clearly() -> None:
    with pytest.raises(JointStructureError, match=r"continuous.*nq = 2.*revolute"):
        load_urdf(urdf_string=_ONE_JOINT.format(kind="continuous"))


def test_floating_joint_is_refused_clearly() -> None:
    with pytest.raises(JointStructureError, match=r"'floating'.*fixed-base"):
        load_urdf(urdf_string=_ONE_JOINT.format(kind="floating"))


@pytest.mark.parametrize("g", [0.0, -1.0, float("nan"), (0.0, 1.0)])
def test_bad_gravity(g) -> None:
    with pytest.raises(NonPhysicalParameterError, match="gravity"):
        load_urdf(urdf_path("rassor.urdf"), g)


def test_unknown_link_names_the_links() -> None:
    robot = load_urdf(urdf_path("rassor.urdf"))
    with pytest.raises(UrdfError, match=r"no link named 'bucket'.*regolith"):
        robot.link_frame("bucket")
    with pytest.raises(UrdfError, match="fixed to the world"):
        robot.link_frame("base_link")


# --- CLI ----------------------------------------------------------------------------------


def test_cli_json(capsys) -> None:
    path = urdf_path("excavator_3dof.urdf")
    assert main(["base-params", "--urdf", str(path), "--gravity", "9.80665", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_base_rigid"] == 9 and out["n_friction"] == 6
    first = out["base_parameters"][0]
    assert first["name"] == "boom.mx"
    terms = {(t["link"], t["name"]): t["coefficient"] for t in first["combination"]}
    assert terms.keys() == {("boom", "mx"), ("stick", "m"), ("bucket", "m")}
    assert terms[("stick", "m")] == pytest.approx(1.8, abs=1e-12)
    assert len(out["base_parameters"]) == 15


def test_cli_text_and_error(capsys, tmp_path) -> None:
    assert main(["base-params"]) == 0
    text = capsys.readouterr().out
    assert "6 rigid base parameters (of 20 standard) + 4 friction" in text
    bad = tmp_path / "c.urdf"
    bad.write_text(_ONE_JOINT.format(kind="continuous"))
    assert main(["base-params", "--urdf", str(bad)]) == 2
    assert "continuous" in capsys.readouterr().err
