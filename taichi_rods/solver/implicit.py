"""The implicit integrator: BDF2 on the model of the Verlet step, solved by Newton's method.

Every quantity y of the state (positions, velocities, angular velocities, and the directors in
the exponential coordinates phi of Q = exp(-[phi]x) Q_n) takes the step

    y_n+1 = a1 y_n + a2 y_n-1 + beta h f(y_n+1)

with (a1, a2, beta) = (4/3, -1/3, 2/3) (BDF2: second order, L-stable, so the stretch and shear
waves the Verlet step must resolve are damped out in a step), and (1, 0, 1) (backward Euler)
for the first step of a run or after the state was replaced. The unknowns are the new node
velocities and element angular velocities; residual.py evaluates the step's residual from the
Verlet kernel's stages, for many copies of the batch in one launch, with the contact pairs (S7)
that touch at the start of a step held in contact over it (residual.ResidualArrays.held).

Newton's method with the Jacobian kept across iterations and steps (modified Newton), each
system on its own, all of them in one launch (residual.iterate, a system per task) that runs a
system's iterations until its update is within the tolerance, or it wants its Jacobian formed
again, or it fails. A system wants its Jacobian on the first step, when beta h changes, and when
its iteration contracts by less than SLOW_CONTRACTION (then at the current iterate, as Newton's
own; if the update grew, at the iterate before, unless the Jacobian is that iterate's). The
wanted Jacobians are formed by finite differences over a colouring of their pattern
(jacobian.py), from one launch of every system's coloured copies, which also forms again those
of the systems already done (at the iterate of their last residual); one launch factorises them
(sparse_lu.py), and the iterations go on. A system's iteration ends with the update that moves
every node by at most NEWTON_TOL element lengths and turns every element by at most NEWTON_TOL
rad. An update that would move a node by more than MAX_MOVE element lengths (or turn an element
by more than MAX_MOVE rad) is cut to that size; such iterations walk towards a solution far from
the guess (a transient at the start of a run), and do not count towards MAX_ITERATIONS, up to
MAX_ITERATIONS_WITH_CUTS in all. A step that does not get there, or whose residual is not
finite, is taken again (ImplicitStepper._step); one that still fails stops the run. The results
do not depend on the number of CPU threads.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import residual
from .residual import ResidualArrays
from .jacobian import Pattern
from .sparse_lu import Factors
from ..model.layouts import ELEMENT, NEWTON, STATUS
from ..model.system import Model
from ..model.state import State

BDF2 = (4.0 / 3.0, -1.0 / 3.0, 2.0 / 3.0)
BACKWARD_EULER = (1.0, 0.0, 1.0)
FD_STEP = 1e-7         # finite-difference perturbation: node moves / element length, turns (rad)
NEWTON_TOL = 1e-6      # accepted update: node moves / element length, element turns (rad), per step
MAX_ITERATIONS = 12    # Newton iterations one step may take, not counting those whose update was cut
MAX_ITERATIONS_WITH_CUTS = 60  # and counting them
SLOW_CONTRACTION = 0.5  # an update shrinking less than this: form the Jacobian again
MAX_MOVE = 0.05        # the largest update taken at once: node moves / element length, turns (rad)
MAX_HALVINGS = 4       # a step Newton's method cannot finish is cut into at most 2^4 substeps


@dataclass
class Counters:
    """What the implicit steps cost: steps (substeps included), rejected steps (taken again in
    substeps), Newton iterations (summed over steps, the batch's slowest system per step),
    Jacobians formed, residual evaluations (per step the most of any system, and one launch of
    the coloured copies per Jacobian), and the most iterations one step took."""
    steps: int = 0
    rejected: int = 0
    iterations: int = 0
    jacobians: int = 0
    residuals: int = 0
    max_iterations: int = 0

    def summary(self) -> dict:
        return {"implicit_steps": self.steps, "implicit_rejected_steps": self.rejected,
                "implicit_newton_iterations_per_step": self.iterations / max(self.steps, 1),
                "implicit_newton_iterations_max": self.max_iterations,
                "implicit_jacobians": self.jacobians, "implicit_residual_evaluations": self.residuals}


class ImplicitStepper:
    """BDF2 steps of h = dt_s for a batch (see the module docstring); `launch` advances a State
    in place as the Verlet kernels' launches do."""

    def __init__(self, model: Model, dt_s: float):
        m = self.model = model
        self.h = float(dt_s)
        self.pattern = Pattern.of(m)
        self._arrays = ResidualArrays(m, self.pattern.count, self.pattern.colour)
        size = m.n_nodes + m.n_elements
        bc = m.batch * self.pattern.count
        self._r, self._x, self._q = np.zeros((m.batch, size, 3)), np.zeros((m.batch, m.n_nodes, 3)), np.zeros(
            (m.batch, m.n_elements, 3, 3))
        self._rk, self._xk, self._qk = np.zeros((bc, size, 3)), np.zeros((bc, m.n_nodes, 3)), np.zeros(
            (bc, m.n_elements, 3, 3))
        l_min = m.element_params[:, :, ELEMENT.l0].min(axis=1)  # (B,)
        # per unknown: the length a velocity unknown's node moves is measured in; 1 for angles
        self._scale = np.concatenate([np.repeat(l_min[:, None], 3 * m.n_nodes, axis=1),
                                      np.ones((m.batch, 3 * m.n_elements))], axis=1)
        self._lu = Factors(self.pattern, m.batch)  # every system's Jacobian, factorised
        self._lu_c = np.full(m.batch, np.nan)  # the weight beta h it was formed for
        self._prev: tuple | None = None  # (x, u) of the step before the current state, and psi: its turn back
        self._prev2: np.ndarray | None = None  # u of the step before that
        self._prev_h = self.h  # the step those were taken at
        self._last: tuple | None = None  # (step, x, v, q, w) as this stepper left the state
        self._held_x: np.ndarray | None = None  # the positions the residual's contact pairs were held at
        self.counters = Counters()
        self.failure: str | None = None  # why the last launch stopped, if it did
        self.failure_entity = 0  # where: node i < N, element i - N

    # -- the residual ---------------------------------------------------------------------
    def _residual(self, t: float, c: float, hist: tuple, u: np.ndarray) -> np.ndarray:
        """The residual (B, n) at the rates u (B, n); the positions and directors they give are
        left in self._x, self._q."""
        m = self.model
        self._arrays.evaluate(t, c, u.reshape(m.batch, -1, 3), *hist, self._r, self._x, self._q)
        self.counters.residuals += 1
        return self._r.reshape(m.batch, -1).copy()

    def _jacobian(self, t: float, c: float, hist: tuple, u: np.ndarray, r0: np.ndarray,
                  wanted: np.ndarray | None = None) -> np.ndarray:
        """Form and factorise the Jacobians at u (residual r0) for weight c of the systems in
        `wanted` (all if None), from one launch of every system's coloured copies; the mask of
        those with a singular or non-finite pivot block (sparse_lu.py)."""
        k = self.pattern.count
        b = self.model.batch
        delta = FD_STEP * self._scale / c
        self._arrays.evaluate_coloured(t, c, np.ascontiguousarray(u.reshape(b, -1, 3)), delta, *hist, self._rk,
                                       self._xk, self._qk)
        self.counters.residuals += 1
        self.counters.jacobians += 1
        wanted = np.ones(b, dtype=bool) if wanted is None else wanted
        failed = self._lu.form(self._rk.reshape(k * b, -1), r0, delta, wanted)
        self._lu_c[wanted] = np.where(failed[wanted], np.nan, c)
        return failed

    def _solve(self, r: np.ndarray) -> np.ndarray:
        """The Newton update (B, n) for the residual r (B, n) with every system's factorised
        Jacobian, in one launch (sparse_lu.py)."""
        return self._lu.solve(r)

    # -- one step -------------------------------------------------------------------------
    def _history(self, st: State, coeffs: tuple) -> tuple:
        """(u_hist, p_hist, Q_n) of the residual for the step from st (residual.py)."""
        a1, a2, _ = coeffs
        b = st.x.shape[0]
        u_n = np.concatenate([st.v, st.w], axis=1)
        if a2 == 0.0:
            return (u_n, np.concatenate([st.x, np.zeros_like(st.w)], axis=1), st.q.copy())
        x_p, u_p, psi = self._prev
        return (a1 * u_n + a2 * u_p, np.concatenate([a1 * st.x + a2 * x_p, a2 * psi], axis=1), st.q.copy())

    def _step(self, st: State, step: int) -> int:
        """One step of st to step + 1; the index of a system that failed, else -1. A step that
        modified Newton cannot finish (a rejected step) is taken again by Newton's method with a
        new Jacobian at every iterate, then as 2, 4, ... 2^MAX_HALVINGS substeps, each series
        started by a backward Euler step."""
        if self._attempt(st, (step + 1) * self.h, self.h) < 0:
            return -1
        self.counters.rejected += 1
        bad = self._attempt(st, (step + 1) * self.h, self.h, newton=True)
        if bad < 0:
            return -1
        saved = st.copy()
        for level in range(1, MAX_HALVINGS + 1):
            n = 2 ** level
            self._prev = self._prev2 = None
            for j in range(n):
                bad = self._attempt(st, step * self.h + (j + 1) * self.h / n, self.h / n, newton=True)
                if bad >= 0:
                    break
            if bad < 0:
                self._prev = self._prev2 = None  # the next step starts again (its history was at h / n)
                return -1
            for name in ("x", "v", "q", "w"):
                getattr(st, name)[...] = getattr(saved, name)
        self.failure += f", also in {2 ** MAX_HALVINGS} substeps"
        return bad

    def _attempt(self, st: State, t: float, h: float, newton: bool = False) -> int:
        """One step of st over h to time t, BDF2 on the history of steps of h (backward Euler
        without one), by modified Newton (newton: a new Jacobian at every iterate); the index of
        a system that failed, else -1 (st is left as it was)."""
        m = self.model
        if self._prev is not None and self._prev_h != h:
            self._prev = self._prev2 = None
        coeffs = BDF2 if self._prev is not None else BACKWARD_EULER
        c = coeffs[2] * h
        if m.n_contacts and not np.array_equal(self._held_x, st.x):
            self._arrays.hold_contacts(st.x)
            self._held_x = st.x.copy()
        hist = self._history(st, coeffs)
        b = m.batch
        u_now = np.concatenate([st.v.reshape(b, -1), st.w.reshape(b, -1)], axis=1)
        if self._prev2 is not None:  # the guess: the rates extrapolated from the last three steps
            u = 3.0 * (u_now - self._prev[1].reshape(b, -1)) + self._prev2.reshape(b, -1)
        elif self._prev is not None:
            u = 2.0 * u_now - self._prev[1].reshape(b, -1)
        else:
            u = u_now.copy()
        u3 = np.ascontiguousarray(u.reshape(b, -1, 3))
        ctl = np.zeros((b, NEWTON.count), np.int32)  # each system's Newton row (residual.py)
        ctl[:, NEWTON.wants_jacobian] = True if newton else ~(self._lu_c == c)  # (NaN: none formed yet)
        last = np.full(b, np.inf)  # the size of each system's last update taken
        du = np.zeros_like(u3)
        psi = np.zeros_like(st.w)  # exp(-[psi]x) Q_n+1 = Q_n: the next step's history
        before = u3.copy()  # the iterate each system's last update was made from
        arrays = (self._scale, before, du, psi, ctl, last)
        limits = (NEWTON_TOL, MAX_ITERATIONS, MAX_ITERATIONS_WITH_CUTS, MAX_MOVE, SLOW_CONTRACTION)
        while True:
            self._arrays.iterate(t, c, newton, limits, u3, *hist, self._r, self._x, self._q, arrays,
                                 self._lu.kernel_arrays)
            status = ctl[:, NEWTON.status]
            failed = np.nonzero(status >= residual.NOT_FINITE)[0]
            if failed.size:
                k = int(failed[0])
                self.failure_entity = int(ctl[k, NEWTON.entity])
                if status[k] == residual.NOT_FINITE:
                    self.failure = "the implicit step's residual is not finite (Newton's method diverged)"
                else:
                    self.failure = (f"Newton's method did not converge in {ctl[k, NEWTON.iterations]} iterations "
                                    f"(last update {last[k]:.3g}, tolerance {NEWTON_TOL:g}, in element lengths and "
                                    "radians)")
                return k
            wanted = status == residual.WANTS_JACOBIAN
            if not wanted.any():
                break
            # every system's Jacobian, as the launch serves them all: at its iterate, or for one
            # done at the iterate its last residual was evaluated at (its update within tolerance)
            done = status == residual.DONE
            at = np.where(done[:, None], before.reshape(b, -1), u3.reshape(b, -1))
            singular = self._jacobian(t, c, hist, at, self._r.reshape(b, -1), wanted | done)
            if singular.any():
                k = int(np.nonzero(singular)[0][0])
                self.failure = "the implicit step's Jacobian is singular or not finite"
                self.failure_entity = int(np.argmax(np.abs(self._r[k]).max(axis=1)))
                return k
            ctl[wanted, NEWTON.fresh] = 1
            ctl[wanted, NEWTON.wants_jacobian] = 0
            ctl[wanted, NEWTON.status] = residual.RUNNING
            last[wanted] = np.inf
        iterations = int(ctl[:, NEWTON.iterations].max())
        self.counters.residuals += int(ctl[:, NEWTON.evaluations].max())
        self.counters.steps += 1
        self.counters.iterations += iterations
        self.counters.max_iterations = max(self.counters.max_iterations, iterations)
        self._prev2 = None if self._prev is None else self._prev[1]
        self._prev = (st.x.copy(), u_now.reshape(b, -1, 3), psi)
        self._held_x = self._x.copy()  # (settle held the contact pairs at the new positions)
        self._prev_h = h
        st.x[...] = self._x
        st.q[...] = self._q
        st.v[...] = u3[:, : m.n_nodes]
        st.w[...] = u3[:, m.n_nodes:]
        return -1

    # -- a launch -------------------------------------------------------------------------
    def _continues(self, st: State) -> bool:
        """Whether st is the state this stepper left (else its history no longer applies)."""
        if self._last is None:
            return False
        step, x, v, q, w = self._last
        return (st.step == step and np.array_equal(st.x, x) and np.array_equal(st.v, v)
                and np.array_equal(st.q, q) and np.array_equal(st.w, w))

    def launch(self, st: State, n_steps: int, rec_every: int, rec_q: bool):
        """n_steps steps of st in place, recording every rec_every steps: (B, R, N, 3) positions
        and velocities and (B, R, E, 3, 3) directors or None. A system that fails stops the
        launch: its status row says at which step (STATUS), `failure` says why."""
        m = self.model
        if not self._continues(st):
            self._prev = self._prev2 = None
        n_rec = n_steps // rec_every
        rec_x = np.zeros((m.batch, n_rec, m.n_nodes, 3))
        rec_v = np.zeros_like(rec_x)
        rec_qq = np.zeros((m.batch, n_rec, m.n_elements, 3, 3)) if rec_q else None
        for s in range(n_steps):
            bad = self._step(st, st.step + s)
            if bad >= 0:
                st.status[bad, STATUS.stopped] = 1
                st.status[bad, STATUS.step] = s
                self._last = None
                break
            if (s + 1) % rec_every == 0:
                r = (s + 1) // rec_every - 1
                rec_x[:, r] = st.x
                rec_v[:, r] = st.v
                if rec_q:
                    rec_qq[:, r] = st.q
        self._last = (st.step + n_steps, st.x.copy(), st.v.copy(), st.q.copy(), st.w.copy())
        return rec_x, rec_v, rec_qq
