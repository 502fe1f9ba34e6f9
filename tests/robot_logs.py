"""The shipped robots the estimate and hostile-input tests run on, their exciting trajectories
and simulated runs and logs (each made once per session), and the in-process CLI refusal check.

The paper's arm follows its §V trajectory; the others the hand-made exciting trajectory of
tests/test_sim_robots.py (inside their limits, at rest at t = 0).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from test_sim_robots import exciting_trajectory

from rassor_pin.cli import main
from rassor_pin.control.trajectory import CosineTrajectory, paper_trajectory
from rassor_pin.io.log_writing import write_log
from rassor_pin.model.loading import EARTH_GRAVITY, LUNAR_GRAVITY, load_model
from rassor_pin.model.robot import RobotModel
from rassor_pin.sim.sensors import SensorModel
from rassor_pin.sim.simulation import SimulationResult, simulate


@dataclass(frozen=True)
class Shipped:
    """One shipped robot of these tests.

    Attributes:
        urdf: Its file in urdf/.
        gravity: The gravity it is simulated under [m/s²].
        duration: Length of its runs [s]: the paper's trajectory excites θ by ~7.5 s; the
            exciting trajectory the base parameters of the others by ~3 s (rassor_full) and
            ~5.7 s (excavator).
        noise_free_kg: Largest |m̂ − m| of a noise-free round trip [kg], from the window
            integrals' trapezoidal quadrature: measured 7e-8 kg on the paper's 10 s (gap
            included), 8.1e-5 kg on rassor_full's 6 s (a faster trajectory), 0.014 kg (2.4e-4
            of 60 kg) on the excavator's (a 1-tonne arm under k = 18000 at 1 kHz); × 2.5.
        offset_Nm: Largest error of a torque-offset column on a noise-free log [N·m]: the same
            quadrature error lands there (measured 2.9e-7, 1.3e-5, 0.22 N·m); × 2.5 or more.
    """

    urdf: str
    gravity: float
    duration: float
    noise_free_kg: float
    offset_Nm: float


ROBOTS = {
    "rassor": Shipped("rassor.urdf", LUNAR_GRAVITY, 10.0, 1e-5, 3e-6),
    "rassor_full": Shipped("rassor_full.urdf", LUNAR_GRAVITY, 6.0, 2e-4, 4e-5),
    "excavator_3dof": Shipped("excavator_3dof.urdf", EARTH_GRAVITY, 6.0, 0.035, 0.6),
}
"""The paper's arm, the two-drum RASSOR and the 3-joint excavator."""
NAMES = list(ROBOTS)
PERFECT = SensorModel()
"""Perfect sensors."""


@functools.cache
def robot(name: str) -> RobotModel:
    s = ROBOTS[name]
    return load_model(s.urdf, s.gravity, with_geometry=False)


def trajectory(r: RobotModel) -> CosineTrajectory:
    """The paper's §V trajectory on its robot, else the exciting one."""
    return paper_trajectory() if r.paper is not None else exciting_trajectory(r)


@functools.cache
def run(
    name: str,
    sensors: SensorModel = PERFECT,
    duration: float | None = None,
    masses: tuple[tuple[str, float], ...] = (),
) -> SimulationResult:
    """A closed-loop run of a shipped robot (its duration by default; payload masses set)."""
    r = robot(name).with_payload_masses(dict(masses)) if masses else robot(name)
    return simulate(r, trajectory(r), duration=duration or ROBOTS[name].duration, sensors=sensors)


@functools.cache
def log_text(name: str, sensors: SensorModel = PERFECT, velocity: bool = True) -> str:
    """The CSV text of :func:`run`'s log."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return write_log(run(name, sensors), Path(d) / "log.csv", velocity=velocity).read_text(
            encoding="utf-8"
        )


def urdf_args(name: str, gravity: bool = True) -> list[str]:
    """``--urdf`` (and ``--gravity``) of a shipped robot on the command line."""
    s = ROBOTS[name]
    return ["--urdf", s.urdf, *(["--gravity", f"{s.gravity:g}"] if gravity else [])]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every regular file under ``folder`` → its bytes."""
    return {str(p): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_line_error(err: str) -> None:
    """stderr holds one error line; its only other lines are argparse's usage block."""
    lines = err.splitlines()
    errors = [ln for ln in lines if ln.startswith("rassor-pin ") and ": error: " in ln]
    usage = [ln for ln in lines if ln.startswith(("usage: ", " "))]
    assert len(errors) == 1 and len(errors) + len(usage) == len(lines), err


def refused(capfd, folder: Path, argv: list[str], *fragments: str) -> str:  # type: ignore[no-untyped-def]
    """Run the CLI in-process: exit 2, one error line on stderr naming every fragment, no
    traceback, no file under ``folder`` changed. Returns stderr."""
    before = snapshot(folder)
    status = main(argv)
    out, err = capfd.readouterr()
    assert status == 2, f"{argv=} exited {status}; stdout {out!r}, stderr {err!r}"
    assert "Traceback" not in err, err
    one_line_error(err)
    for fragment in fragments:
        assert fragment in err, f"{fragment!r} not in stderr: {err}"
    assert snapshot(folder) == before, "a file changed"
    return err
