"""The plant: Pinocchio's forward dynamics with friction, integrated exactly through friction
switches, with payload masses that may change.

q̈ = ABA(q, q̇, τ − F_v q̇ − F_s sgn(q̇)) is integrated by RK4. Within a step the Coulomb sign
of each joint is held fixed, so every RK4 step integrates a smooth right-hand side. When a
joint's velocity changes sign inside the step, the crossing is located (regula falsi,
Illinois, on the step fraction), the state is advanced to it and the rest of the step is
integrated with the new sign. A joint at rest takes the sign of the acceleration it would
have without Coulomb friction (no stiction; sgn(0) = 0 everywhere,
:func:`rassor_pin.params.coulomb_sign`).

Payload masses (:meth:`Plant.set_payload_masses`): each payload link's mass is set on its
body once per control period (material enters and leaves at the body's velocity: no thrust
term, see :mod:`rassor_pin.sim.excavation`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.inertia import inertia_from_parameters
from ..model.robot import RobotModel
from . import _plant_kernels as _k

__all__ = ["Plant"]

MAX_SWITCHES = 4
"""Coulomb sign switches located within one RK4 step (more are integrated through)."""
SWITCH_ITERATIONS = 6
"""Regula-falsi iterations locating one switch."""


class Plant:
    """RK4 on Pinocchio's ABA with the URDF's viscous + Coulomb friction (module doc); with
    ``variable_payload`` the payload masses may change (the model is copied)."""

    def __init__(self, robot: RobotModel, variable_payload: bool = False) -> None:
        self.robot = robot
        self.model = robot.model.copy() if variable_payload else robot.model
        self.data = self.model.createData()
        n, nq = robot.nv, robot.model.nq
        self.n = n
        self.fv = np.asarray(robot.model.damping, dtype=float).copy()
        self.fs = np.asarray(robot.model.friction, dtype=float).copy()
        self.has_coulomb = bool(np.any(self.fs != 0))
        self.cmap = robot.config_map
        w = self._w = np.zeros((len(_k.ROWS), max(n, nq)))
        row = {name: w[i, :n] for i, name in enumerate(_k.ROWS)}
        row["offset"][:], row["fv"][:], row["fs"][:] = robot.q_offset, self.fv, self.fs
        row["coulomb"][0] = float(self.has_coulomb)
        self._cfg = w[_k.ROWS.index("cfg"), :nq]
        self._v, self._t1 = row["v"], row["tau1"]
        self._qn, self._vn, self._tn = row["q_next"], row["v_next"], row["tau_next"]
        self._sgn = np.zeros(n)
        self._bodies = self._payload_bodies()
        self._masses = np.array([p.mass for p in robot.payloads])

    def _payload_bodies(self) -> list[tuple[int, np.ndarray, list[tuple[int, np.ndarray]]]]:
        """Per body carrying payloads: (joint id, its parameters without them, [(payload
        index, parameters per kg)])."""
        out: dict[int, list[tuple[int, np.ndarray]]] = {}
        for k, p in enumerate(self.robot.payloads):
            out.setdefault(p.body, []).append((k, p.per_kg()))
        empty = self.robot.empty_parameters()
        return [(b, empty[10 * (b - 1) : 10 * b].copy(), links) for b, links in out.items()]

    def set_payload_masses(self, masses: np.ndarray) -> None:
        """Each payload link's mass [kg] (the robot's payload order); a no-op when unchanged."""
        if np.array_equal(masses, self._masses):
            return
        for body, empty, links in self._bodies:
            params = empty.copy()
            for k, per_kg in links:
                params += float(masses[k]) * per_kg
            self.model.inertias[body] = inertia_from_parameters(params)
        self._masses = np.array(masses, dtype=float)

    def accel(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, sgn: np.ndarray) -> np.ndarray:
        """q̈ at (q, v) under τ with the Coulomb signs ``sgn``."""
        cfg = self.robot.config(q)
        return np.array(pin.aba(self.model, self.data, cfg, v, tau - self.fv * v - self.fs * sgn))

    def _rk4(self, q, v, tau, sgn, dt):  # type: ignore[no-untyped-def]
        """One RK4 step; returns views (q, v) of the workspace, overwritten by the next."""
        m, d, aba, stage, w, cm = self.model, self.data, pin.aba, _k.rk4_stage, self._w, self.cmap
        cfg, tn, vn = self._cfg, self._tn, self._vn
        _k.rk4_begin(q, v, tau, sgn, dt, w, cm)
        stage(1, aba(m, d, cfg, self._v, self._t1), w, cm)
        stage(2, aba(m, d, cfg, vn, tn), w, cm)
        stage(3, aba(m, d, cfg, vn, tn), w, cm)
        stage(4, aba(m, d, cfg, vn, tn), w, cm)
        return self._qn, vn

    def step(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int):  # type: ignore[no-untyped-def]
        """Advance (q, v) over h [s] in n RK4 steps under the constant torque τ."""
        dt = h / n
        for _ in range(n):
            q, v = self._step_one(q, v, tau, dt)
        return q, v

    def _step_one(self, q, v, tau, dt):  # type: ignore[no-untyped-def]
        """One RK4 step; the common case (no joint at rest or reversing) in five compiled
        calls, else :meth:`_step_switching` from the start (the same arithmetic)."""
        w, stage, aba, m, d, cm = self._w, _k.rk4_stage, pin.aba, self.model, self.data, self.cmap
        if _k.rk4_begin_smooth(q, v, tau, dt, w, cm):
            cfg, tn, vn = self._cfg, self._tn, self._vn
            stage(1, aba(m, d, cfg, self._v, self._t1), w, cm)
            stage(2, aba(m, d, cfg, vn, tn), w, cm)
            stage(3, aba(m, d, cfg, vn, tn), w, cm)
            if not stage(4, aba(m, d, cfg, vn, tn), w, cm):
                return self._qn.copy(), vn.copy()
        return self._step_switching(q, v, tau, dt)

    def _start_sign(self, q, v, tau):  # type: ignore[no-untyped-def]
        sgn = self._sgn
        sgn[:] = np.sign(v)
        if self.has_coulomb and np.any(v == 0.0):
            a = self.accel(q, v, tau, sgn)
            sgn = np.where(v == 0.0, np.sign(a), sgn)
        return sgn

    def _step_switching(self, q, v, tau, dt):  # type: ignore[no-untyped-def]
        """One step through every Coulomb sign switch inside it."""
        sgn = self._start_sign(q, v, tau)
        remaining = dt
        for _ in range(MAX_SWITCHES):
            qn, vn = self._rk4(q, v, tau, sgn, remaining)
            if not self.has_coulomb or not np.any((sgn != 0) & (vn * sgn < 0)):
                return qn.copy(), vn.copy()
            qn, vn = qn.copy(), vn.copy()  # the searches below reuse the workspace
            f_best, j_best = self._earliest_crossing(q, v, vn, tau, sgn, remaining)
            q, v = self._rk4(q, v, tau, sgn, f_best * remaining)
            q, v = q.copy(), v.copy()
            v[j_best] = 0.0
            remaining *= 1.0 - f_best
            sgn = sgn.copy()
            sgn[j_best] = 0.0
            a = self.accel(q, v, tau, sgn)
            sgn[j_best] = np.sign(a[j_best])
            if remaining <= 0.0:
                return q, v
        qn, vn = self._rk4(q, v, tau, sgn, remaining)
        return qn.copy(), vn.copy()

    def _earliest_crossing(self, q, v, vn, tau, sgn, remaining):  # type: ignore[no-untyped-def]
        """(fraction of the step, joint) of the first velocity crossing against its sign."""
        crossed = (sgn != 0) & (vn * sgn < 0)
        f_best, j_best = 1.0, 0
        for j in np.flatnonzero(crossed):
            lo, hi = 0.0, 1.0
            v_lo, v_hi = float(v[j]), float(vn[j])
            f = 1.0
            for _it in range(SWITCH_ITERATIONS):
                f = lo + (hi - lo) * v_lo / (v_lo - v_hi)
                _, vf = self._rk4(q, v, tau, sgn, f * remaining)
                vj = float(vf[j])
                if abs(vj) <= 1e-12:
                    break
                if vj * v_lo > 0:
                    lo, v_lo = f, vj
                    v_hi *= 0.5
                else:
                    hi, v_hi = f, vj
                    v_lo *= 0.5
            if f < f_best:
                f_best, j_best = f, int(j)
        return f_best, j_best
