"""The exciting-trajectory design on every shipped robot and a UR5 with a flange payload.

Per robot: the design's wall time, its base frequency, the predicted σ of each payload mass
after the score's horizon along q = q_d (1 kHz ICL stack, unit torque noise, torque offsets
fitted alongside), the largest fraction of any speed / acceleration / effort limit used, and
the closed loop started at rest on the trajectory (the robot's default gains and stack,
1 kHz): time to 1 % mass error (the first time after which it stays within 1 %) and the final
error, without noise and with white sensor noise σ_q = 1e-4 rad, σ_q̇ = 1e-3 rad/s,
σ_τ = 0.01 N·m (seed 0). Prints a markdown table::

    python benchmarks/bench_excitation.py [--fast] [--duration 10]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import tomli_w

from rassor_pin.cli.excite import scenario_document
from rassor_pin.design import DesignSettings, PayloadResponse, design_excitation
from rassor_pin.model.files import example_robot_urdf, urdf_path
from rassor_pin.model.loading import load_model
from rassor_pin.sim.scenario import load_scenario, run_scenario
from rassor_pin.sim.summary import summarize

PAYLOAD = """<link name="payload"><inertial><origin xyz="0 0 0.05"/><mass value="2.0"/>
<inertia ixx="0.002" iyy="0.002" izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="payload_joint" type="fixed"><parent link="tool0"/><child link="payload"/>
<origin xyz="0 0 0"/></joint></robot>"""
NOISE = {"q_noise_std": 1e-4, "dq_noise_std": 1e-3, "tau_noise_std": 0.01, "seed": 0}


def _robots(folder: Path) -> list[tuple[str, Path, float]]:
    ur5 = folder / "ur5_payload.urdf"
    text = example_robot_urdf("ur_description/urdf/ur5_robot.urdf").read_text()
    ur5.write_text(text.replace("</robot>", PAYLOAD), encoding="utf-8")
    shipped = [
        ("rassor.urdf", 1.65),
        ("rassor_drum.urdf", 1.65),
        ("rassor_full.urdf", 1.65),
        ("excavator_3dof.urdf", 9.81),
    ]
    return [(n, urdf_path(n), g) for n, g in shipped] + [("UR5 + 2 kg payload", ur5, 9.81)]


def _closed_loop(doc: dict[str, Any], folder: Path, noisy: bool) -> dict[str, dict[str, Any]]:
    data = {**doc, "sensors": NOISE} if noisy else doc
    path = folder / "s.toml"
    path.write_text(tomli_w.dumps(data), encoding="utf-8")
    return summarize(run_scenario(load_scenario(path))).payloads


def _cell(p: dict[str, Any]) -> str:
    t = p["time_to_1pct_s"]
    err = p["error_final_g"]
    return f"{'never' if t is None else f'{t:.2f}'} / {'—' if err is None else f'{err:.3g}'}"


def _row(
    name: str, path: Path, g: float, settings: DesignSettings, duration: float, folder: Path
) -> str:
    robot = load_model(path, g, with_geometry=False)
    response = PayloadResponse(robot)
    start = time.perf_counter()
    result = design_excitation(robot, settings=settings, response=response)
    wall = time.perf_counter() - start
    doc = scenario_document(result, robot, duration=duration, urdf=str(path))
    clean, noisy = _closed_loop(doc, folder, False), _closed_loop(doc, folder, True)
    used = max(result.report.fraction_used().values())
    cells = []
    for link, m in zip(result.links, result.excitation.nominal_masses, strict=True):
        cells.append(
            f"{link} ({m:g} kg): σ {result.sigma[link]:.3g} kg/N·m; "
            f"{_cell(clean[link])}; {_cell(noisy[link])}"
        )
    return (
        f"| {name} | {wall:.1f} | {result.series.omega:.3g} | {100 * used:.0f} % | "
        + "<br>".join(cells)
        + " |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fast", action="store_true", help="the --fast design")
    ap.add_argument("--duration", type=float, default=10.0, help="closed-loop run [s]")
    args = ap.parse_args()
    settings = DesignSettings.fast() if args.fast else DesignSettings()
    print(
        f"design: {'--fast' if args.fast else 'default'} ({settings.solves} local "
        f"optimisations, {settings.harmonics} harmonics, horizon {settings.horizon:g} s); "
        f"closed loop {args.duration:g} s at 1 kHz from rest on the trajectory\n"
    )
    print(
        "| robot | design [s] | ω0 [rad/s] | most of a limit used | per payload: predicted σ "
        "after the horizon; noise-free: time to 1 % [s] / final error [g]; noisy: the same |"
    )
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name, path, g in _robots(folder):
            print(_row(name, path, g, settings, args.duration, folder), flush=True)


if __name__ == "__main__":
    main()
