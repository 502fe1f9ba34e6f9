"""What a meshcat scene shows of a run: :class:`Playback`, from a result or a saved run.

A playback holds, one row per sample, the joint coordinates q and the desired q_d, each
payload link's estimated mass m̂ (and σ) and true mass, and θ̂ when it is the paper's θ (for
the estimated centre of mass). :func:`playback_of` makes one from a
:class:`~rassor_pin.sim.simulation.SimulationResult` (m̂ is
:func:`~rassor_pin.sim.summary.mass_history`, the causal history that ``simulate`` saves) or
passes a :class:`Playback` (e.g. a :class:`~rassor_pin.viz.replay.Replay`) through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from .timing import check_fps

if TYPE_CHECKING:
    from ..model.robot import RobotModel

__all__ = ["Playback", "frame_indices", "playback_of", "reference_masses"]


@dataclass(frozen=True, eq=False)
class Playback:
    """A run as the scene shows it (N joints, P payload links).

    Attributes:
        t: Sample times [s], (n,).
        q: Joint coordinates [rad or m], (n, N).
        qd: Desired coordinates [rad or m], (n, N), or ``None`` (no ghost).
        m_hat: Each payload link's estimated mass [kg], (n, P), NaN where not identifiable.
        m_true: Each payload link's true mass [kg], (n, P).
        robot: The robot.
        m_std: The estimate's standard deviation [kg], (n, P), or ``None``.
        theta_hat: θ̂(t), (n, 9), when it is the paper's θ, else ``None``.
        estimator: Name of the mass estimate (for the overlay).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray | None
    m_hat: np.ndarray
    m_true: np.ndarray
    robot: RobotModel
    m_std: np.ndarray | None = None
    theta_hat: np.ndarray | None = None
    estimator: str = "physical"

    @property
    def duration(self) -> float:
        """Time span of the run [s]."""
        return float(self.t[-1] - self.t[0]) if self.t.size else 0.0

    @property
    def links(self) -> tuple[str, ...]:
        """The payload links, in the columns' order."""
        return self.robot.payload_links

    def index_at(self, t: float) -> int:
        """The last sample at or before t [s] (the first one before the run)."""
        i = int(np.searchsorted(self.t, t + 1e-12, side="right") - 1)
        return int(np.clip(i, 0, self.t.size - 1))


def playback_of(run: Any) -> Playback:
    """A run as a :class:`Playback`: itself, or made from a simulation result (module doc).

    Raises:
        TypeError: neither a playback nor a simulation result.
    """
    if isinstance(run, Playback):
        return run
    needed = ("t", "q", "qd", "theta_hat", "robot", "param", "masses_true")
    if not all(hasattr(run, name) for name in needed):
        raise TypeError(
            f"cannot show a {type(run).__name__}: give a SimulationResult, a Replay "
            "(load_replay(DIR)) or a Playback"
        )
    from ..sim.summary import mass_history

    robot = run.robot
    m_hat = np.asarray(mass_history(run), dtype=float).reshape(run.t.size, len(robot.payloads))
    paper = run.param.kind == "paper" and robot.paper is not None
    from ..estimation.estimators import DEFAULT_ESTIMATOR

    return Playback(
        t=np.asarray(run.t, dtype=float),
        q=np.asarray(run.q, dtype=float),
        qd=np.asarray(run.qd, dtype=float),
        m_hat=m_hat,
        m_true=np.asarray(run.masses_true(), dtype=float),
        robot=robot,
        m_std=getattr(run, "m_std_online", None),
        theta_hat=np.asarray(run.theta_hat, dtype=float) if paper else None,
        estimator="online tracker"
        if getattr(run, "tracker", None) is not None
        else DEFAULT_ESTIMATOR,
    )


def reference_masses(play: Playback) -> np.ndarray:
    """Each link's reference mass [kg], (P,): the largest true mass of the run, else the
    URDF's, else 1 kg (a sphere at its reference mass has the scene's marker radius)."""
    out = np.ones(len(play.robot.payloads))
    for k, p in enumerate(play.robot.payloads):
        col = play.m_true[:, k] if play.m_true.size else np.zeros(0)
        top = float(np.nanmax(col)) if col.size and np.isfinite(col).any() else 0.0
        out[k] = top if top > 0 else (p.mass if p.mass > 0 else 1.0)
    return out


def frame_indices(t: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices and times [s] of animation frames every 1/fps of simulated time (the
    first sample at or after each frame's time).

    Raises:
        ValueError: a bad fps, or no samples.
    """
    fps = check_fps(fps)
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        raise ValueError("the run has no samples")
    span = float(t[-1] - t[0])
    n = math.floor(span * fps + 1e-9) + 1
    times = t[0] + np.arange(n) / fps
    idx = np.clip(np.searchsorted(t, times - 1e-9), 0, t.size - 1)
    return idx, t[idx]
