"""Advance a frozen Model in time: chunked kernel launches, sampled records, progress,
interruption that keeps what was computed, and instability detection."""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..runtime import fpenv
from . import kernels, lanes, layout
from .implicit import ImplicitStepper
from .. import runtime
from ..checks import finite, positive
from ..errors import InputError, InstabilityError
from ..runtime.interrupts import DeferredInterrupt
from ..runtime.threads import available_cores
from .partition import auto_parts, partition
from .stability import stable_dt
from ..model.state import State
from ..model.layouts import STATUS
from ..model.system import Model

INTEGRATORS = ("verlet", "implicit")
MAX_STEPS = 10**11  # steps one run may ask for: 28 hours of the swimmer at 1e6 steps/s
MAX_LAUNCH_STEPS = 2**31 - 1  # the kernel counts a launch's steps in 32 bits
FIRST_LAUNCH_STEPS = 50_000  # at most, before the step rate is known (the first launch also compiles)
SPLIT_STEPS = 20_000  # a record interval up to this long is never cut across launches


def check_step_count(n_steps: float, what: str) -> None:
    """Refuse, before anything compiles, a run that asks for more than MAX_STEPS steps."""
    if not n_steps <= MAX_STEPS:  # also refuses NaN and inf
        raise InputError(f"{what}: {n_steps:.3g} steps asked for; allowed at most {MAX_STEPS:.0e} steps: "
                         "use a larger time step or a shorter duration")


@dataclass
class Records:
    """Sampled states: times_s (R,), positions_m (B, R, N, 3), velocities_m_per_s (B, R, N, 3),
    directors (B, R, E, 3, 3) or None. `interrupted` is True when the run was stopped early."""

    times_s: np.ndarray
    positions_m: np.ndarray
    velocities_m_per_s: np.ndarray
    directors: np.ndarray | None = None
    interrupted: bool = False
    wall_time_s: float = 0.0


@dataclass
class _Parts:
    times: list = field(default_factory=list)
    x: list = field(default_factory=list)
    v: list = field(default_factory=list)
    q: list = field(default_factory=list)


class Simulator:
    """Integration of a batch of systems: position Verlet (integrator "verlet", the paper's
    scheme), or BDF2 solved by Newton's method (integrator "implicit", implicit.py: steps set by
    the motion, not by the stretch and shear waves, for viscous systems).

    With Verlet, dt_s above the stable estimate (`stable_dt_s`) is refused unless
    allow_unstable_dt=True; the implicit step has no such bound.
    arch None runs on the architecture already initialised (runtime.init; the CPU if none), so
    code that builds its own simulators runs where its caller initialised Taichi.

    The step runs in one of two kernels: kernels.advance, one system per thread (or its parts),
    or lanes.advance, 4 or 8 systems as the SIMD lanes of one thread (2-2.5x the throughput of
    the first per system on one core; the results agree to round-off, not bit for bit). use_lanes
    None takes lanes.advance for a batch of at least lanes.MIN_BATCH systems on the CPU layout with
    no parts asked for; True asks for it (refused where it does not apply); False never. The
    choice, and the lanes' width (lanes.width_for), depend on the model alone, never on the
    thread count, so a batch gives the same bits whatever runs it.
    """

    def __init__(self, model: Model, dt_s: float, *, allow_unstable_dt: bool = False,
                 arch: str | None = None, threads: int | None = None, parts: int | None = None,
                 use_lanes: bool | None = None, integrator: str = "verlet"):
        if integrator not in INTEGRATORS:
            raise InputError(f"integrator: got {integrator!r}; allowed: {', '.join(map(repr, INTEGRATORS))}")
        self.integrator = integrator
        self.model = model
        self.dt_s = positive("dt_s", dt_s, unit="s")
        self.stable_dt_s = stable_dt(model)
        if integrator == "implicit" and use_lanes:
            raise InputError("use_lanes: True, but the implicit integrator has its own kernel; allowed: None or False")
        if integrator == "verlet" and self.dt_s > self.stable_dt_s and not allow_unstable_dt:
            raise InputError(f"dt_s: {self.dt_s:.3g} s exceeds the stable time step estimate "
                             f"{self.stable_dt_s:.3g} s; use dt_s <= {self.stable_dt_s:.3g} "
                             "(or allow_unstable_dt=True to override)")
        runtime.init(arch, threads)
        self.layout = layout.current()  # the kernel loop's layout (layout.py)
        m = model
        implicit = integrator == "implicit"
        self._implicit = ImplicitStepper(model, self.dt_s) if implicit else None
        self._lanes = lanes.LaneBatch(model) if not implicit and self._wants_lanes(use_lanes, parts) else None
        self.parts = 1 if self.uses_lanes or implicit else self._parts(parts)
        self._part_i = partition(m.elem_rod, m.vor_left, m.n_nodes, self.parts)
        self._sync = np.zeros((m.batch, kernels.LINE * (self.parts + 1)), dtype=np.int32)
        self._part_check = np.zeros((m.batch, kernels.LINE // 2 * self.parts))
        self.state: State = m.state()  # what advances; replace it with load_state()
        self._rods = kernels.Rods(m.elem_rod, m.vor_left, m.node_mass, 1.0 / m.node_mass, m.element_params,
                                  m.voronoi_params, m.system_params)  # one object: kernels.launch loads it once

    def set_state(self, *, positions_m=None, velocities_m_per_s=None, directors=None,
                  omegas_rad_per_s=None) -> None:
        """Replace parts of the current state: (B, N, 3) positions and velocities, (B, E, 3, 3)
        directors, (B, E, 3) angular velocities in the local frame."""
        m = self.model
        for name, value, attr, shape in (
                ("positions_m", positions_m, "x", (m.batch, m.n_nodes, 3)),
                ("velocities_m_per_s", velocities_m_per_s, "v", (m.batch, m.n_nodes, 3)),
                ("directors", directors, "q", (m.batch, m.n_elements, 3, 3)),
                ("omegas_rad_per_s", omegas_rad_per_s, "w", (m.batch, m.n_elements, 3))):
            if value is not None:
                getattr(self.state, attr)[...] = finite(name, value, shape=shape)

    def load_state(self, state: State) -> None:
        """Continue from `state` (e.g. a checkpoint's): it must be this model's shape; the
        simulator advances a copy of it."""
        self.state = State.from_arrays(state.to_arrays(), self.model.state(), "state")

    def _parts(self, parts: int | None) -> int:
        """Threads per system: automatic (partition.auto_parts) or as asked; 1 on a GPU and in
        the gpu layout."""
        threads = runtime.cpu_threads() if self.layout == "cpu" else 0
        m = self.model
        if parts is None:
            return auto_parts(m.batch, m.n_elements, min(threads, available_cores())) if threads else 1
        if not isinstance(parts, (int, np.integer)) or parts < 1:
            raise InputError(f"parts: got {parts!r}; allowed: an integer >= 1")
        if parts > 1 and not threads:
            raise InputError("parts: a system can only be split across CPU threads; use parts=1 on a GPU")
        if parts > 1 and parts * m.batch > threads:
            raise InputError(f"parts: got {parts} for a batch of {m.batch} on {threads} threads; allowed range "
                             f"1..{max(1, threads // m.batch)} (all parts of all systems must run at once)")
        return int(parts)

    def integrator_summary(self) -> dict:
        """The integrator and, for the implicit one, what its steps cost so far (implicit.Counters)."""
        out = {"integrator": self.integrator}
        if self._implicit is not None:
            out.update(self._implicit.counters.summary())
        return out

    @property
    def uses_lanes(self) -> bool:
        """Whether the lane kernel (lanes.py) advances this model; see the class docstring."""
        return self._lanes is not None

    @property
    def lane_width(self) -> int | None:
        """Systems per vector in the lane kernel (lanes.width_for), or None where it does not run."""
        return None if self._lanes is None else self._lanes.width

    def _wants_lanes(self, use_lanes: bool | None, parts: int | None) -> bool:
        """Whether the lane kernel should run this model (see the class docstring)."""
        if use_lanes not in (None, True, False):
            raise InputError(f"use_lanes: got {use_lanes!r}; allowed: None (automatic), True or False")
        m = self.model
        why_not = ("it runs on the CPU layout only" if self.layout != "cpu"
                   else "a system split into parts runs in kernels.advance" if parts not in (None, 1)
                   else None)
        if use_lanes is True and why_not:
            raise InputError(f"use_lanes: True, but {why_not}; allowed: None or False here")
        if use_lanes is None:
            return why_not is None and lanes.pays(m.batch)
        return bool(use_lanes)

    # ----------------------------------------------------------------------------------------
    def _launch(self, n_steps: int, rec_every: int, rec_q: bool):
        if not 1 <= n_steps <= MAX_LAUNCH_STEPS or not 1 <= rec_every <= MAX_LAUNCH_STEPS:
            raise ValueError(f"a launch counts its steps in 32 bits: got {n_steps} steps, records every {rec_every}")
        st = self.state
        if self._implicit is not None:
            rx, rv, rq = self._implicit.launch(st, n_steps, rec_every, rec_q)
        elif self._lanes is not None:
            rx, rv, rq = self._lanes.launch(st, n_steps, self.dt_s, rec_every, rec_q)
        else:
            rx, rv, rq = self._launch_per_system(n_steps, rec_every, rec_q)
        fpenv.restore()  # the kernels leave this thread flushing subnormals to zero
        times = (st.step + rec_every * np.arange(1, n_steps // rec_every + 1)) * self.dt_s
        return times, rx, rv, rq

    def _launch_per_system(self, n_steps: int, rec_every: int, rec_q: bool):
        """One launch of kernels.advance: the records (B, R, N, 3) of positions and velocities
        and (B, R, E, 3, 3) of directors (or None), R = n_steps // rec_every."""
        m, st = self.model, self.state
        n_rec = n_steps // rec_every
        rec_x = np.zeros((m.batch, max(n_rec, 1), m.n_nodes, 3))
        rec_v = np.zeros_like(rec_x)
        rec_qq = np.zeros((m.batch, max(n_rec, 1), m.n_elements, 3, 3)) if rec_q else np.zeros((1, 1, 1, 3, 3))
        self._sync[:] = 0
        kernels.launch(
            n_steps, float(st.step), self.dt_s, rec_every, int(rec_q),
            self._rods,
            st,
            constraints=kernels.Feature(m.n_constraints, m.constraint_index, m.constraint_params),
            forces=kernels.Feature(m.n_forces, m.force_index, m.force_params),
            spheres=kernels.Feature(m.n_spheres, m.sphere_index, m.sphere_params),
            joints=kernels.Feature(m.n_joints, m.joint_index, m.joint_params),
            muscles=kernels.Feature(m.n_muscles, m.muscle_index, m.muscle_params),
            contacts=kernels.Feature(m.n_contacts, m.contact_index, m.contact_params),
            waveforms=kernels.Waveforms(m.waveform_params, m.waveform_tables),
            samples=kernels.Samples(rec_x, rec_v, rec_qq),
            parts=kernels.Parts(self.parts, self._part_i, self._sync, self._part_check, self.parts > 1))
        return rec_x[:, :n_rec], rec_v[:, :n_rec], (rec_qq[:, :n_rec] if rec_q else None)

    def advance(self, n_steps: int) -> None:
        """Advance n_steps with no records (for timing and warm-up): one kernel launch, or several
        of at most MAX_LAUNCH_STEPS."""
        if not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise InputError(f"n_steps: got {n_steps!r}; allowed: an integer >= 1")
        check_step_count(n_steps, "n_steps")
        left = int(n_steps)
        while left > 0:
            todo = min(left, MAX_LAUNCH_STEPS)
            self._launch(todo, todo, False)
            self._advance_clock(todo)
            left -= todo
            self._check_finite(todo)

    def run(self, *, duration_s: float | None = None, n_steps: int | None = None, record_every: int = 1,
            record_directors: bool = False, progress: Callable[[float, float], None] | None = None,
            chunk_wall_s: float = 0.5, record_offset: int = 0, wall_limit_s: float | None = None) -> Records:
        """Advance by duration_s (rounded to whole steps) or n_steps; sample every record_every steps.

        Launches are sized by wall time (about chunk_wall_s each, whatever the time step), and a
        record interval may span several launches. record_offset: steps of the current record
        interval already done before this call (a run continued from a checkpoint), so the first
        record comes after record_every - record_offset steps. wall_limit_s: return (not
        interrupted) after the launch that passes this many wall seconds, e.g. to write a
        checkpoint; `step` says how far the run got.
        progress(done_fraction, sim_time_s) is called after each launch. Ctrl-C or SIGTERM between launches
        returns the records made so far with interrupted=True. NaN/inf raises InstabilityError
        carrying those records.
        """
        if (duration_s is None) == (n_steps is None):
            raise InputError("run: give exactly one of duration_s or n_steps")
        if duration_s is not None:
            wanted = positive("duration_s", duration_s, unit="s") / self.dt_s
            check_step_count(wanted, "duration_s")
            n_steps = int(round(wanted))
        if not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise InputError(f"n_steps: got {n_steps!r}; allowed: an integer >= 1")
        check_step_count(n_steps, "n_steps")
        if not isinstance(record_offset, (int, np.integer)) or not 0 <= record_offset < max(record_every, 1):
            raise InputError(f"record_offset: got {record_offset!r}; allowed range 0..record_every - 1")
        if not isinstance(record_every, (int, np.integer)) or not 1 <= record_every <= n_steps + record_offset:
            raise InputError(f"record_every: got {record_every!r}; allowed range 1..{n_steps + record_offset}")
        parts = _Parts()
        done = 0
        since = int(record_offset)  # steps into the current record interval
        wanted_steps = min(record_every * max(1, 200 // record_every), FIRST_LAUNCH_STEPS)
        wall0 = _time.perf_counter()
        with DeferredInterrupt() as stop:
            try:
                while done < n_steps and not stop.requested:
                    todo, kernel_every = self._next_launch(wanted_steps, n_steps - done, record_every, since)
                    t_start = _time.perf_counter()
                    times, rx, rv, rq = self._launch(todo, kernel_every, record_directors)
                    elapsed = _time.perf_counter() - t_start
                    self._advance_clock(todo)
                    done += todo
                    parts.times.append(times)
                    parts.x.append(rx)
                    parts.v.append(rv)
                    if rq is not None:
                        parts.q.append(rq)
                    self._check_finite(todo, lambda: self._records(parts, False, wall0))
                    if progress is not None:
                        progress(done / n_steps, self.state.time_s)
                    since = (since + todo) % record_every
                    rate = todo / max(elapsed, 1e-9)
                    wanted_steps = max(1, int(min(rate * chunk_wall_s, MAX_LAUNCH_STEPS - 1)))
                    if wall_limit_s is not None and _time.perf_counter() - wall0 >= wall_limit_s:
                        break
            except KeyboardInterrupt:  # raised by a progress callback
                stop.requested = True
        interrupted = stop.requested and done < n_steps
        return self._records(parts, interrupted, wall0)

    @staticmethod
    def _next_launch(wanted: int, left: int, record_every: int, since: int) -> tuple[int, int]:
        """(steps, the kernel's record interval) of the next launch, about `wanted` steps: whole
        record intervals unless one is longer than SPLIT_STEPS and takes more than two launches'
        time, else a piece of the current interval that records only if it completes it (the
        kernel records where (s + 1) % interval == 0). A launch ends with the half step a record
        needs anyway, so launches of whole intervals give the same result however they are cut;
        an interval cut into pieces (only at tiny time steps) differs from one launch by
        round-off, and where the cuts fall depends on the machine's speed."""
        whole = record_every <= max(2 * wanted, SPLIT_STEPS)
        if since == 0 and left >= record_every and whole:
            todo = max(record_every, min(wanted, left, MAX_LAUNCH_STEPS // record_every * record_every))
            return todo - todo % record_every, record_every
        todo = min(wanted, left, record_every - since)
        return todo, (todo if since + todo == record_every else todo + 1)

    def _records(self, parts: _Parts, interrupted: bool, wall0: float) -> Records:
        m = self.model
        if parts.times:
            times = np.concatenate(parts.times)
            x = np.concatenate(parts.x, axis=1)
            v = np.concatenate(parts.v, axis=1)
            q = np.concatenate(parts.q, axis=1) if parts.q else None
        else:
            times = np.zeros(0)
            x = np.zeros((m.batch, 0, m.n_nodes, 3))
            v = x.copy()
            q = None
        return Records(times, x, v, q, interrupted, _time.perf_counter() - wall0)

    def _advance_clock(self, steps: int) -> None:
        """Count a launch's steps; the time comes from the step alone, however the run was cut."""
        self.state.step += steps
        self.state.time_s = self.state.step * self.dt_s

    def _where_unstable(self, b: int) -> tuple[str, int | None]:
        """The rod of system b where the state stopped being finite, and the node within it: the
        first non-finite node; else (only a rotation ran away) the rod of the first element with
        non-finite directors or angular velocity, or of the fastest-spinning element (node None)."""
        m, st = self.model, self.state
        if self._implicit is not None:  # where Newton's method failed: the state itself is the last good one
            entity = self._implicit.failure_entity
            if entity < m.n_nodes:
                rod = m.rod_of_node(entity)
                return rod, entity - m.rod_nodes(rod).start
            return m.rod_names[int(m.elem_rod[entity - m.n_nodes])], None
        bad_nodes = np.nonzero(~np.all(np.isfinite(st.x[b]), axis=1))[0]
        if bad_nodes.size:
            rod = m.rod_of_node(int(bad_nodes[0]))
            return rod, int(bad_nodes[0]) - m.rod_nodes(rod).start
        bad = ~(np.all(np.isfinite(st.q[b]), axis=(1, 2)) & np.all(np.isfinite(st.w[b]), axis=1))
        element = int(np.nonzero(bad)[0][0]) if bad.any() else int(np.argmax(np.linalg.norm(st.w[b], axis=1)))
        return m.rod_names[int(m.elem_rod[element])], None

    def _check_finite(self, launch_steps: int, records: Callable[[], Records] | None = None) -> None:
        """Raise InstabilityError if the kernel marked a system unstable in the launch just done:
        the first such system, the rod and node where the state stopped being finite, and the
        step the kernel wrote; with the records made before that step, if `records` gives them."""
        st = self.state
        failed = st.unstable_systems()
        if failed.size == 0:
            return
        b = int(failed[0])
        step = st.step - launch_steps + int(st.status[b, STATUS.step]) + 1  # 1-based index of the bad step
        t_fail = step * self.dt_s
        rod, node = self._where_unstable(b)
        kept = None
        if records is not None:
            kept = records()
            keep = kept.times_s < t_fail
            kept.times_s = kept.times_s[keep]
            kept.positions_m = kept.positions_m[:, keep]
            kept.velocities_m_per_s = kept.velocities_m_per_s[:, keep]
            if kept.directors is not None:
                kept.directors = kept.directors[:, keep]
        where = f"rod {rod!r}" + (f", node {node}" if node is not None else "")
        if self._implicit is not None:
            what = f"the implicit step failed ({self._implicit.failure})"
            hint = f"try a smaller step (dt_s <= {self.dt_s / 4:.3g} s, or more run.implicit_steps_per_period)"
        else:
            what, hint = "unstable: NaN/inf or a runaway rotation", instability_hint(self.dt_s, self.stable_dt_s)
        raise InstabilityError(
            f"{what} in system {b}, {where}, at step {step} (t = {t_fail:.6g} s) with dt = {self.dt_s:.3g} s; " + hint,
            system=b, rod=rod, step=step, time_s=t_fail, stable_dt_s=self.stable_dt_s, records=kept, node=node)


def instability_hint(dt_s: float, stable_dt_s: float) -> str:
    """What to try after an instability at time step dt_s, given the stable estimate: a step
    below the estimate if dt_s is above it; else the estimate (made for the rod at rest) is not
    the limit, and the loads or deformations are."""
    if dt_s > stable_dt_s:
        return f"the stable time step estimate is {stable_dt_s:.3g} s: try dt_s <= {stable_dt_s:.3g} s"
    return (f"dt is already within the stable time step estimate {stable_dt_s:.3g} s, which holds for small "
            f"deformations: large loads or deformations need a smaller step (try dt_s <= {dt_s / 10:.3g} s) "
            "or smaller loads")
