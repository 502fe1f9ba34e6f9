"""What a meshcat scene shows of a run: :class:`Playback`, from a result or a saved run.

One row per sample: q and q_d, each payload link's m̂ (and σ) and true mass, and θ̂ when it is
the paper's θ (for the estimated centre of mass). :func:`playback_of` makes one from a
:class:`~rassor_pin.sim.simulation.SimulationResult` (m̂ is
:func:`~rassor_pin.sim.summary.mass_history`, the causal history ``simulate`` saves) or passes
a :class:`Playback` (e.g. a :class:`~rassor_pin.viz.replay.Replay`) through.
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
    """A run as the scene shows it (n samples, N joints, P payload links).

    Attributes:
        t: Sample times [s], (n,). q, qd: Joint and desired coordinates [rad or m], (n, N)
            (``qd`` ``None``: no ghost).
        m_hat, m_true: Each payload link's estimated (NaN: not identifiable) and true mass
            [kg], (n, P). m_std: The estimate's σ [kg], (n, P), or ``None``.
        robot: The robot. theta_hat: θ̂(t), (n, 9), when it is the paper's θ, else ``None``.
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

    def index_at(self, t: float) -> int:
        """The last sample at or before t [s] (the first one before the run)."""
        i = int(np.searchsorted(self.t, t + 1e-12, side="right") - 1)
        return int(np.clip(i, 0, self.t.size - 1))


def playback_of(run: Any) -> Playback:
    """A run as a :class:`Playback` (module doc); TypeError for anything else."""
    if isinstance(run, Playback):
        return run
    if not all(
        hasattr(run, n) for n in ("t", "q", "qd", "theta_hat", "robot", "param", "masses_true")
    ):
        raise TypeError(
            f"cannot show a {type(run).__name__}: give a SimulationResult, a Replay "
            "(load_replay(DIR)) or a Playback"
        )
    from ..estimation.estimators import DEFAULT_ESTIMATOR
    from ..sim.summary import mass_history

    robot = run.robot
    paper = run.param.kind == "paper" and robot.paper is not None
    tracked = getattr(run, "tracker", None) is not None
    return Playback(
        t=np.asarray(run.t, dtype=float),
        q=np.asarray(run.q, dtype=float),
        qd=np.asarray(run.qd, dtype=float),
        m_hat=np.asarray(mass_history(run), dtype=float).reshape(run.t.size, len(robot.payloads)),
        m_true=np.asarray(run.masses_true(), dtype=float),
        robot=robot,
        m_std=getattr(run, "m_std_online", None),
        theta_hat=np.asarray(run.theta_hat, dtype=float) if paper else None,
        estimator="online tracker" if tracked else DEFAULT_ESTIMATOR,
    )


def reference_masses(play: Playback) -> np.ndarray:
    """Each link's reference mass [kg], (P,): the run's largest true mass, else the URDF's,
    else 1 kg (a sphere at its reference mass has the scene's marker radius)."""
    out = np.ones(len(play.robot.payloads))
    for k, p in enumerate(play.robot.payloads):
        col = play.m_true[:, k] if play.m_true.size else np.zeros(0)
        top = float(np.nanmax(col)) if col.size and np.isfinite(col).any() else 0.0
        out[k] = top if top > 0 else (p.mass if p.mass > 0 else 1.0)
    return out


def frame_indices(t: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample indices and times [s] of animation frames every 1/fps of simulated time (the
    first sample at or after each frame's time); ValueError for a bad fps or no samples."""
    fps = check_fps(fps)
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        raise ValueError("the run has no samples")
    n = math.floor(float(t[-1] - t[0]) * fps + 1e-9) + 1
    idx = np.clip(np.searchsorted(t, t[0] + np.arange(n) / fps - 1e-9), 0, t.size - 1)
    return idx, t[idx]
