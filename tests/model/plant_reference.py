"""The slow reference plant: plant.py's discretisation transcribed literally, one substep at a
time, with two separate ``fractional.RLIntegral`` objects (whose update is itself checked against
a scalar transcription of its documented equations in tests/fractional), and every time signal
evaluated per substep with the component's scalar-time method. The fast plant must reproduce it
bit for bit."""

from __future__ import annotations

from fomuav_link.fractional import RLIntegral


class ReferencePlant:
    """``FractionalPlant``'s documented algorithm, step by step (no fused operator, no batching
    over substeps). Same constructor arguments as FractionalPlant (params, dt, substeps, memory,
    tol, horizon); ``reset()`` and ``step(u_c, k) -> (x, v, m_true, u_applied, saturated)``."""

    def __init__(self, params, dt, substeps, memory="soe", tol=1e-10, horizon=3600.0):
        self.p, self.dt, self.substeps = params, dt, substeps
        self.h = dt / substeps
        self.kw = dict(order=params.alpha, dt=self.h, shape=(params.n, 3), memory=memory, tol=tol, horizon=horizon)
        self.reset()

    def reset(self):
        self.iv, self.ix = RLIntegral(**self.kw), RLIntegral(**self.kw)
        self.x, self.v = self.p.x0.copy(), self.p.v0.copy()

    def _acc(self, u_c, t):
        p = self.p
        act = p.actuator.apply(u_c, t)  # sat(G u_c + f(t)), f at this one time
        m = p.payload.total_mass(t)
        acc = (act.u + p.disturbance.value(t)) / m[:, None]
        acc[:, 2] -= p.g
        return acc, act, m

    def step(self, u_c, k):
        p = self.p
        for i in range(self.substeps):
            j = k * self.substeps + i
            a0, _, _ = self._acc(u_c, j * self.h)
            a1, act, m = self._acc(u_c, (j + 1) * self.h)
            v_new = p.v0 + self.iv.step(a0, a1)
            self.x = p.x0 + self.ix.step(self.v, v_new)
            self.v = v_new
        return self.x.copy(), self.v.copy(), m, act.u, act.saturated

    def get_state(self):
        return {"x": self.x.copy(), "v": self.v.copy(), "iv": self.iv.get_state(), "ix": self.ix.get_state()}
