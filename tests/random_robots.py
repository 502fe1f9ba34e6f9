"""Random fixed-base URDFs (serial chains and trees of revolute, continuous and prismatic
joints) for tests.

Every body gets a random physically consistent inertia (positive mass, principal moments that
satisfy the triangle inequality, centre of mass and principal axes anywhere), every joint a
random axis, origin and friction, so no structure the base parameters could lean on is built in.

:data:`RANDOM_ROBOTS` names the robots the regressor and base-parameter tests run on;
:func:`load_random` loads one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def _v(x: np.ndarray) -> str:
    return " ".join(f"{c:.17g}" for c in x)


def _inertial(rng: np.random.Generator) -> str:
    mass = rng.uniform(0.5, 5.0)
    a, b = rng.uniform(0.02, 0.2, 2)
    c = rng.uniform(abs(a - b) + 0.01, a + b)  # principal moments ∝ triangle-satisfying sides
    moments = mass * np.array([b * b + c * c, a * a + c * c, a * a + b * b]) / 12.0
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = Q @ np.diag(moments) @ Q.T
    xyz = rng.uniform(-0.3, 0.3, 3)
    i = inertia
    return (
        f'<inertial><origin xyz="{_v(xyz)}" rpy="0 0 0"/>'
        f'<mass value="{mass:.17g}"/>'
        f'<inertia ixx="{i[0, 0]:.17g}" ixy="{i[0, 1]:.17g}" ixz="{i[0, 2]:.17g}" '
        f'iyy="{i[1, 1]:.17g}" iyz="{i[1, 2]:.17g}" izz="{i[2, 2]:.17g}"/></inertial>'
    )


def random_urdf(
    parents: Sequence[int],
    seed: int,
    *,
    prismatic: Sequence[int] = (),
    payload_on: Sequence[int] = (),
    continuous: Sequence[int] = (),
) -> str:
    """A URDF whose joint k (1-based) hangs below body ``parents[k-1]`` (0 = the fixed base).

    Args:
        parents: Parent body of each joint, e.g. (0, 1, 2) a chain, (0, 1, 1, 3) a tree.
        seed: Seed of the random geometry and inertias.
        prismatic: 1-based joints that are prismatic (the others revolute).
        payload_on: 1-based bodies that carry a fixed link ``payload{k}`` with its own inertia.
        continuous: 1-based joints that are ``continuous`` (no position limits; Pinocchio's
            configuration of each is (cos, sin)).
    """
    rng = np.random.default_rng(seed)
    parts = ['<?xml version="1.0"?>', '<robot name="random">', '<link name="body0"/>']
    for k, parent in enumerate(parents, start=1):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        xyz = rng.uniform(-0.5, 0.5, 3)
        rpy = rng.uniform(-np.pi, np.pi, 3)
        kind = "prismatic" if k in prismatic else "continuous" if k in continuous else "revolute"
        lo, hi = (-0.5, 0.5) if kind == "prismatic" else (-3.0, 3.0)
        bounds = "" if kind == "continuous" else f'lower="{lo}" upper="{hi}" '
        parts.append(
            f'<joint name="j{k}" type="{kind}"><parent link="body{parent}"/>'
            f'<child link="body{k}"/>'
            f'<origin xyz="{_v(xyz)}" '
            f'rpy="{_v(rpy)}"/>'
            f'<axis xyz="{_v(axis)}"/>'
            f'<limit {bounds}effort="100" velocity="3"/>'
            f'<dynamics damping="{rng.uniform(0.1, 2):.17g}" '
            f'friction="{rng.uniform(0.1, 1):.17g}"/>'
            "</joint>"
        )
        parts.append(f'<link name="body{k}">{_inertial(rng)}</link>')
        if k in payload_on:
            xyz = rng.uniform(-0.2, 0.2, 3)
            rpy = rng.uniform(-np.pi, np.pi, 3)
            parts.append(
                f'<joint name="payload{k}_joint" type="fixed"><parent link="body{k}"/>'
                f'<child link="payload{k}"/>'
                f'<origin xyz="{_v(xyz)}" '
                f'rpy="{_v(rpy)}"/></joint>'
            )
            parts.append(f'<link name="payload{k}">{_inertial(rng)}</link>')
    parts.append("</robot>")
    return "\n".join(parts)


@dataclass(frozen=True)
class RandomRobot:
    """One random robot of the tests: :func:`random_urdf`'s arguments, by name."""

    name: str
    parents: tuple[int, ...]
    prismatic: tuple[int, ...] = ()
    continuous: tuple[int, ...] = ()
    payload_on: tuple[int, ...] = ()

    def urdf(self, seed: int = 11) -> str:
        return random_urdf(
            self.parents,
            seed,
            prismatic=self.prismatic,
            payload_on=self.payload_on,
            continuous=self.continuous,
        )


RANDOM_ROBOTS = (
    RandomRobot("chain3", (0, 1, 2)),
    RandomRobot("chain4_prismatic", (0, 1, 2, 3), prismatic=(2,)),
    RandomRobot("tree4", (0, 1, 1, 3)),
    RandomRobot("tree4_continuous", (0, 1, 1, 3), continuous=(1, 3), payload_on=(2, 4)),
)
"""Chains and trees, with prismatic and continuous joints and fixed (payload) links."""

RANDOM_GRAVITY = 9.81
"""Gravity of the random robots [m/s²]."""


def load_random(robot: RandomRobot | str, seed: int = 11, gravity: float = RANDOM_GRAVITY):
    """The random robot (or its name in :data:`RANDOM_ROBOTS`) loaded without geometry."""
    from rassor_pin.model.loading import load_model

    if isinstance(robot, str):
        robot = next(r for r in RANDOM_ROBOTS if r.name == robot)
    return load_model(urdf_string=robot.urdf(seed), gravity=gravity, with_geometry=False)
