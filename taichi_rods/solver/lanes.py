"""The time step with 4 or 8 systems as the SIMD lanes of one float64 vector: kernels.advance's
position Verlet (Eqs. S1-S2), with every feature of a Model.

Every per-element scalar of a group of `width` systems is one `ti.types.vector(width, f64)` and
every quantity is laid out [group][element][component] of such vectors, so that Taichi
scalarises the lanes and LLVM's SLP pass packs them into AVX registers (4 doubles each); the
arrays read or written at every element of every step are Taichi fields (Workspace,
workspace.py), not ndarrays, for that packing to happen. The width is 8 for a batch that gives
each core of the reference machine a group of 8, else 4 (`width_for`), so that a batch of 8
still runs on 2 cores. The stages are stages.py's, at the lanes' width: what the per-system
kernel branches on becomes a select, or a rare per-lane fix-up (the series/closed-form switch of
the rotations). The waveforms (a few per system) are evaluated system by system with the
per-system kernel's `kernels.waveform` into a scratch array, twice per step (at the forces' time
and at the kinematic update's), and the stages read them from there as lanes (`sampled_drive`).

It covers every feature of a Model: clamped and driven tails, the frequency response, the
bench's batches, and the reduced and full swimmers. The kernel is compiled for the features its
model has (stages.present). The step is kernels.advance's, stage for stage and in the same order
(so a run cut into launches at its records gives the bits of one launch here too); its results
agree with kernels.advance to round-off, not bit for bit, since LLVM's fast math orders the
vector arithmetic differently (tests/test_lane_step.py). simulator.Simulator chooses it
(`uses_lanes`).

A group's systems run in one loop: when one goes unstable, the group stops at that step (the
Simulator then raises for the first unstable system, as for the scalar kernel).
"""

import functools

import numpy as np

from ..runtime.backend import ti
from . import kernels, stages, workspace
from .layout import iterations_per_system
from ..model.system import Model
from ..model.layouts import ELEMENT, STATUS, SYSTEM, VORONOI

WIDTHS = (4, 8)  # systems per vector: one or two AVX2 registers of 4 doubles
MIN_BATCH = 8  # the smallest batch the automatic choice runs in lanes (`pays`)
REFERENCE_THREADS = 2  # the cores of the reference machine: batch_cost.COST_THREADS
VALUE, RATE = 0, 1  # the columns of a waveform's value and rate in the scratch array wv
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


def width_for(batch: int) -> int:
    """The systems per vector for a batch: 8 where the batch fills a group of 8 for each core of
    the reference machine, else 4, so that a batch of 8 to 15 still gives each core a group. It
    depends on the batch alone, so a batch gives the same bits whatever machine runs it."""
    return WIDTHS[1] if batch >= WIDTHS[1] * REFERENCE_THREADS else WIDTHS[0]


@ti.func
def waveforms_at(g, t, wav: ti.template(), tab: ti.template(), wv: ti.template(), width: ti.template()):
    """Every waveform of the group's systems at time t (kernels.waveform, system by system) into
    wv (padded batch, W, 2): value, rate. One call site, so that the kernel holds one copy of it."""
    for k, w in ti.ndrange(width, wav.shape[1]):
        b = g * width + k
        r = kernels.waveform(wav, tab, b, w, t)
        wv[b, w, VALUE] = r[0]
        wv[b, w, RATE] = r[1]


@ti.func
def wave(wv: ti.template(), g, w, which: ti.template(), width: ti.template()):
    """Waveform w of the group's systems from waveforms_at: its value (which = VALUE) or its
    rate (which = RATE); 0 for w < 0."""
    out = stages.zeros(width)
    if w >= 0:
        for k in ti.static(range(width)):
            out[k] = wv[g * width + k, w, which]
    return out


@ti.func
def sampled_drive(wv: ti.template(), width: ti.template(), g, w, t):
    """(value, rate) of waveform w of the group's systems at the time of wv: the stages' `drive`
    (stages.py), to which the kernel gives (wv, width) where the per-system kernel gives its
    (wav, tab)."""
    return wave(wv, g, w, VALUE, width), wave(wv, g, w, RATE, width)


def _advance_kernel(width: int):
    """`advance` for groups of `width` systems: a Taichi kernel per width, since the lanes' vector
    type is in its arguments' annotations."""
    lanes = ti.types.vector(width, ti.f64)
    ndl2 = ti.types.ndarray(dtype=lanes, ndim=2)
    ndl3 = ti.types.ndarray(dtype=lanes, ndim=3)
    ndl4 = ti.types.ndarray(dtype=lanes, ndim=4)

    @ti.kernel
    def advance(n_steps: ti.i32, step0: ti.f64, dt: ti.f64, rec_every: ti.i32, rec_q: ti.i32, drag: ti.template(),
                n_g: ti.i32, nn: ti.i32, ne: ti.i32, nv: ti.i32, elem_rod: ti.template(), vor_left: ti.template(),
                mass: ti.template(), inv_mass: ti.template(), ep: ti.template(), vp: ti.template(), gamma: ndl2,
                x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template(), status: ni2,
                n_con: ti.i32, con_i: ni2, con_f: ndl3, n_frc: ti.i32, frc_i: ni2, frc_f: ndl3,
                n_sph: ti.i32, sph_i: ni2, sph_f: ndl3, n_jnt: ti.i32, jnt_i: ni2, jnt_f: ndl3,
                n_mus: ti.i32, mus_i: ni2, mus_f: ndl3, n_cnt: ti.i32, cnt_i: ni2, cnt_f: ndl3,
                wav: nd3, tab: nd3, wv: ti.template(), force: ti.template(), torque: ti.template(),
                length: ti.template(), dil: ti.template(), rec_x: ndl4, rec_v: ndl4, rec_qq: ndl4,
                present: ti.template()):
        """n_steps steps of the first n_g groups of `width` systems (nn nodes, ne elements, nv Voronoi
        regions each) from step step0, recording every rec_every steps: kernels.advance's step and its
        times, stage for stage. The arrays read or written at every element of every step are the
        fields of a Workspace; status (padded batch, 2): as State.status; wv (padded batch, W, 2): the
        waveforms at the time being worked on; present: the features compiled in (stages.present).

        Each pass of the loop is one kinematic update (the kernel's only copy of it), then the forces
        and dynamic update of the next step unless the last update was the first half of a step cut
        at a record: kernels.advance's sequence of updates, with one call site each."""
        h = 0.5 * dt
        for g, it in ti.ndrange(n_g, ti.static(iterations_per_system())):  # one task per group (layout.py)
            stopped = 0
            for k in ti.static(range(width)):
                stopped += status[g * width + k, STATUS.stopped]
            if it == 0 and stopped == 0:
                gam = gamma[g, SYSTEM.damping]
                own = stages.whole(nn, ne, nv)
                s = 0  # steps whose forces are done
                a = h  # the launch starts with a half step to t + dt/2, as after a record
                t_pos = step0 * dt + h
                after_forces = 0  # whether this update completes step s (the one the check follows)
                half_done = 0  # whether it is the first half of a step cut at a record
                while True:
                    check, spin = stages.kinematic_update(g, a, x, v, q, w, own, width)
                    waveforms_at(g, t_pos, wav, tab, wv, width)
                    if ti.static(present & stages.CONSTRAINTS):
                        stages.prescribed_values(g, t_pos, n_con, con_i, con_f, wv, width, sampled_drive, x, q, own,
                                                 width)
                    if after_forces != 0:
                        bad = stages.unstable(check, spin)
                        if bad.max() > 0.0:  # stop the group, remember which systems and when
                            for k in ti.static(range(width)):
                                if bad[k] > 0.0:
                                    status[g * width + k, STATUS.stopped] = 1
                                    status[g * width + k, STATUS.step] = s - 1
                            break
                        if s % rec_every == 0:
                            stages.record(g, s // rec_every - 1, rec_q, x, v, q, rec_x, rec_v, rec_qq, own, width)
                    if s == n_steps:  # a launch ends on a whole step
                        break
                    if half_done != 0:  # the second half of the step cut at a record
                        a = h
                        t_pos = (step0 + s) * dt + h
                        half_done = 0
                        after_forces = 0
                        continue
                    t_half = (step0 + (s + 0.5)) * dt
                    waveforms_at(g, t_half, wav, tab, wv, width)
                    stages.damping_forces(g, gam, mass, v, force, own, width)
                    stages.strains_and_internal_forces(g, gam, drag, elem_rod, ep, x, v, q, w, force, torque, length,
                                                       dil, own, False, width)
                    stages.bending_and_twisting_couples(g, vor_left, elem_rod, vp, x, q, torque, length, own, False,
                                                        width)
                    if ti.static(present & stages.FORCES):
                        stages.point_forces(g, t_half, n_frc, frc_i, frc_f, wv, width, sampled_drive, force, own, width)
                    if ti.static(present & stages.JOINTS):
                        stages.joint_forces(g, t_half, n_jnt, jnt_i, jnt_f, wv, width, sampled_drive, x, v, q, w, force,
                                            torque, width)
                    if ti.static(present & stages.MUSCLES):
                        stages.muscle_forces(g, t_half, n_mus, mus_i, mus_f, wv, width, sampled_drive, elem_rod, ep,
                                             x, q, length, force, torque, width)
                    if ti.static(present & stages.CONTACTS):
                        stages.contact_forces(g, n_cnt, cnt_i, cnt_f, elem_rod, ep, x, v, length, force, width)
                    stages.dynamic_update(g, dt, inv_mass, ep, force, torque, dil, v, w, own, width)
                    if ti.static(present & stages.SPHERES):
                        stages.stokes_spheres(g, dt, n_sph, sph_i, sph_f, inv_mass, ep, dil, v, w, own, width)
                    if ti.static(present & stages.CONSTRAINTS):
                        stages.prescribed_rates(g, t_half, n_con, con_i, con_f, wv, width, sampled_drive, v, w, own,
                                                width)
                    s += 1
                    after_forces = 1
                    a = dt  # straight on to t + dt/2, or a half step where a record is due or the launch ends
                    t_pos = (step0 + s) * dt + h
                    if s % rec_every == 0 or s == n_steps:
                        a = h
                        t_pos = (step0 + s) * dt
                        half_done = 1

    return advance


ADVANCE = {w: _advance_kernel(w) for w in WIDTHS}  # lanes.advance of each width


def to_lanes(a: np.ndarray, width: int) -> np.ndarray:
    """(B, ...) float64, B a multiple of width -> (B / width, ..., width): lane k of group g is
    system g width + k."""
    b = a.shape[0]
    return np.ascontiguousarray(np.moveaxis(a.reshape(b // width, width, *a.shape[1:]), 1, -1))


def from_lanes(a: np.ndarray) -> np.ndarray:
    """The inverse of to_lanes (the width is a's last axis)."""
    return np.moveaxis(a, -1, 1).reshape(a.shape[0] * a.shape[-1], *a.shape[1:-1])


def supports(model: Model) -> bool:
    """Whether the lane step models everything in `model`: every feature a Model has."""
    return isinstance(model, Model)


def pays(batch: int) -> bool:
    """Whether a batch of this many systems is large enough for the automatic choice of the lane
    kernel (simulator.Simulator, and the sweep's cost model): at least MIN_BATCH."""
    return batch >= MIN_BATCH


class Workspace:
    """The arrays that `advance` reads or writes at every element of every step, as Taichi fields
    of one size class (workspace.py says why): groups, nodes (elements, Voronoi regions) and
    waveforms of the systems, each rounded up by workspace.capacity, for groups of `width`
    systems (`WORKSPACES` gives workspace.of_class the maker of each width)."""

    def __init__(self, width: int, groups: int, size: int, waves: int):
        vec = lambda *shape: ti.Vector.field(width, ti.f64, shape=(groups, size, *shape))
        self.mass, self.inv_mass, self.length, self.dil = vec(), vec(), vec(), vec()
        self.ep, self.vp = vec(ELEMENT.count), vec(VORONOI.count)
        self.x, self.v, self.force = vec(3), vec(3), vec(3)
        self.q, self.w, self.torque = vec(9), vec(3), vec(3)
        self.elem_rod, self.vor_left = ti.field(ti.i32, shape=size), ti.field(ti.i32, shape=size)
        self.wv = ti.field(ti.f64, shape=(groups * width, waves, 2))
        self.owner = None


WORKSPACES = {w: functools.partial(Workspace, w) for w in WIDTHS}  # the Workspace maker of each width


class LaneBatch:
    """A Model's static arrays in lanes, padded to whole groups of width_for(batch) systems (the
    last system repeated), and launches of `advance` on a State in the Model's layout."""

    def __init__(self, model: Model):
        self.model = model
        b = model.batch
        self.width = width_for(b)
        self.take = np.r_[np.arange(b), np.full((-b) % self.width, b - 1)].astype(int)
        rows = self._rows
        self.mass, self.inv_mass = rows(model.node_mass), rows(1.0 / model.node_mass)
        self.ep, self.vp = rows(model.element_params), rows(model.voronoi_params)
        self.gamma = rows(model.system_params)
        self.constraints = self._feature(model.n_constraints, model.constraint_index, model.constraint_params)
        self.forces = self._feature(model.n_forces, model.force_index, model.force_params)
        self.spheres = self._feature(model.n_spheres, model.sphere_index, model.sphere_params)
        self.joints = self._feature(model.n_joints, model.joint_index, model.joint_params)
        self.muscles = self._feature(model.n_muscles, model.muscle_index, model.muscle_params)
        self.contacts = self._feature(model.n_contacts, model.contact_index, model.contact_params)
        self.present = stages.present(model.n_constraints, model.n_forces, model.n_spheres, model.n_joints,
                                      model.n_muscles, model.n_contacts)
        self.wav = np.ascontiguousarray(np.asarray(model.waveform_params)[self.take])
        self.tab = np.ascontiguousarray(np.asarray(model.waveform_tables)[self.take])
        self.groups = self.mass.shape[0]
        self.counts = (model.n_nodes, model.n_elements, int(np.asarray(model.vor_left).size))
        self.drag = bool(np.any(model.element_params[:, :, ELEMENT.zeta] > 0.0))
        self.vor_left = np.ascontiguousarray(model.vor_left, dtype=np.int32)
        self.elem_rod = np.ascontiguousarray(model.elem_rod, dtype=np.int32)
        assert self.ep.shape[2] == ELEMENT.count and self.vp.shape[2] == VORONOI.count

    def _rows(self, a) -> np.ndarray:
        return to_lanes(np.asarray(a, dtype=np.float64)[self.take], self.width)

    def _feature(self, count: int, index, params):
        """(count, int32 index rows, parameter rows in lanes); the Model gives at least one row of each."""
        return int(count), np.ascontiguousarray(index, dtype=np.int32), self._rows(params)

    def _space(self) -> Workspace:
        """The Workspace of this batch's size class, with this batch's static arrays in it."""
        ws = workspace.of_class(WORKSPACES[self.width], self.groups, self.counts[0], self.wav.shape[1])
        if ws.owner is not self:
            for name in ("mass", "inv_mass", "ep", "vp"):
                workspace.load(getattr(ws, name), getattr(self, name))
            workspace.load(ws.elem_rod, self.elem_rod, np.int32)
            workspace.load(ws.vor_left, self.vor_left, np.int32)
            ws.owner = self
        return ws

    def launch(self, state, n_steps: int, dt: float, rec_every: int, rec_q: bool):
        """One launch of `advance` on `state` (state.State, advanced in place from its step):
        the records (B, R, N, 3) of positions and velocities and (B, R, E, 3, 3) of directors
        (or None), R = n_steps // rec_every."""
        m, b = self.model, self.model.batch
        ws = self._space()
        g = self.groups
        rows = self._rows
        state_in = {"x": rows(state.x), "v": rows(state.v), "q": rows(state.q.reshape(b, -1, 9)), "w": rows(state.w)}
        for name, a in state_in.items():
            workspace.load(getattr(ws, name), a)
        status = np.ascontiguousarray(state.status[self.take], dtype=np.int32)
        n_rec = max(n_steps // rec_every, 1)
        width = self.width
        rec_x = np.zeros((g, n_rec, m.n_nodes, 3, width))
        rec_v = np.zeros_like(rec_x)
        rec_qq = np.zeros((g, n_rec, m.n_elements, 9, width)) if rec_q else np.zeros((1, 1, 1, 9, width))
        ADVANCE[width](n_steps, float(state.step), dt, rec_every, int(rec_q), self.drag, g, *self.counts,
                ws.elem_rod, ws.vor_left, ws.mass, ws.inv_mass, ws.ep, ws.vp, self.gamma,
                ws.x, ws.v, ws.q, ws.w, status,
                *self.constraints, *self.forces, *self.spheres, *self.joints, *self.muscles, *self.contacts,
                self.wav, self.tab, ws.wv,
                ws.force, ws.torque, ws.length, ws.dil, rec_x, rec_v, rec_qq, self.present)
        n, e = m.n_nodes, m.n_elements
        state.x[...] = from_lanes(workspace.unload(ws.x, g, n))[:b]
        state.v[...] = from_lanes(workspace.unload(ws.v, g, n))[:b]
        state.q[...] = from_lanes(workspace.unload(ws.q, g, e))[:b].reshape(state.q.shape)
        state.w[...] = from_lanes(workspace.unload(ws.w, g, e))[:b]
        state.status[...] = status[:b]
        got = n_steps // rec_every
        rq = from_lanes(rec_qq)[:b, :got].reshape(b, got, m.n_elements, 3, 3) if rec_q else None
        return from_lanes(rec_x)[:b, :got], from_lanes(rec_v)[:b, :got], rq
