"""The time step with 8 systems as the SIMD lanes of one float64 vector: kernels.advance's
position Verlet (Eqs. S1-S2), with every feature of a Model.

Every per-element scalar of 8 systems is one `ti.types.vector(8, f64)` and every quantity is laid
out [group][element][component] of such vectors, so that Taichi scalarises the lanes and LLVM's
SLP pass packs them into AVX registers (4 doubles each); the arrays read or written at every
element of every step are Taichi fields (Workspace, workspace.py), not ndarrays, for that packing
to happen. The stages are stages.py's, at the width of 8 lanes: what the per-system kernel
branches on becomes a select, or a rare per-lane fix-up (the series/closed-form switch of the
rotations). The waveforms (a few per system) are evaluated system by system with the
per-system kernel's `kernels.waveform` into a scratch array, twice per step (at the forces' time
and at the kinematic update's), and the stages read them from there as lanes (`sampled_drive`).

It covers every feature of a Model: clamped and driven tails, the frequency response, the
bench's batches, and the reduced and full swimmers. The step is kernels.advance's, stage for
stage and in the same order (so a run cut into launches at its records gives the bits of one
launch here too); its results agree with kernels.advance to round-off, not bit for bit, since
LLVM's fast math orders the vector arithmetic differently (tests/test_lane_step.py).
simulator.Simulator chooses it (`uses_lanes`).

A group's 8 systems run in one loop: when one goes unstable, the group stops at that step (the
Simulator then raises for the first unstable system, as for the scalar kernel).
"""

import numpy as np

from ..runtime.backend import ti
from . import kernels, stages, workspace
from .layout import iterations_per_system
from ..model.system import Model
from ..model.layouts import ELEMENT, STATUS, SYSTEM, VORONOI

LANES = 8  # systems per vector: two AVX2 registers of 4 doubles
VALUE, RATE = 0, 1  # the columns of a waveform's value and rate in the scratch array wv
lanes = ti.types.vector(LANES, ti.f64)
ndl2 = ti.types.ndarray(dtype=lanes, ndim=2)
ndl3 = ti.types.ndarray(dtype=lanes, ndim=3)
ndl4 = ti.types.ndarray(dtype=lanes, ndim=4)
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


@ti.func
def waveforms_at(g, t, wav: ti.template(), tab: ti.template(), wv: ti.template()):
    """Every waveform of the group's systems at time t (kernels.waveform, system by system) into
    wv (padded batch, W, 2): value, rate. One call site, so that the kernel holds one copy of it."""
    for k, w in ti.ndrange(LANES, wav.shape[1]):
        b = g * LANES + k
        r = kernels.waveform(wav, tab, b, w, t)
        wv[b, w, VALUE] = r[0]
        wv[b, w, RATE] = r[1]


@ti.func
def wave(wv: ti.template(), g, w, which: ti.template()):
    """Waveform w of the group's 8 systems from waveforms_at: its value (which = VALUE) or its
    rate (which = RATE); 0 for w < 0."""
    out = lanes(0.0)
    if w >= 0:
        for k in ti.static(range(LANES)):
            out[k] = wv[g * LANES + k, w, which]
    return out


@ti.func
def sampled_drive(wv: ti.template(), unused: ti.template(), g, w, t):
    """(value, rate) of waveform w of the group's systems at the time of wv: the stages' `drive`
    (stages.py), which the per-system kernel gives (wav, tab, t) alike."""
    return wave(wv, g, w, VALUE), wave(wv, g, w, RATE)


@ti.kernel
def advance(n_steps: ti.i32, step0: ti.f64, dt: ti.f64, rec_every: ti.i32, rec_q: ti.i32, drag: ti.template(),
            n_g: ti.i32, nn: ti.i32, ne: ti.i32, nv: ti.i32, elem_rod: ti.template(), vor_left: ti.template(),
            mass: ti.template(), inv_mass: ti.template(), ep: ti.template(), vp: ti.template(), gamma: ndl2,
            x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template(), status: ni2,
            n_con: ti.i32, con_i: ni2, con_f: ndl3, n_frc: ti.i32, frc_i: ni2, frc_f: ndl3,
            n_sph: ti.i32, sph_i: ni2, sph_f: ndl3, n_jnt: ti.i32, jnt_i: ni2, jnt_f: ndl3,
            n_mus: ti.i32, mus_i: ni2, mus_f: ndl3, n_cnt: ti.i32, cnt_i: ni2, cnt_f: ndl3,
            wav: nd3, tab: nd3, wv: ti.template(), force: ti.template(), torque: ti.template(), length: ti.template(),
            dil: ti.template(), rec_x: ndl4, rec_v: ndl4, rec_qq: ndl4):
    """n_steps steps of the first n_g groups of 8 systems (nn nodes, ne elements, nv Voronoi
    regions each) from step step0, recording every rec_every steps: kernels.advance's step and its
    times, stage for stage. The arrays read or written at every element of every step are the
    fields of a Workspace; status (padded batch, 2): as State.status; wv (padded batch, W, 2): the
    waveforms at the time being worked on.

    Each pass of the loop is one kinematic update (the kernel's only copy of it), then the forces
    and dynamic update of the next step unless the last update was the first half of a step cut
    at a record: kernels.advance's sequence of updates, with one call site each."""
    h = 0.5 * dt
    for g, it in ti.ndrange(n_g, ti.static(iterations_per_system())):  # one task per group (layout.py)
        stopped = 0
        for k in ti.static(range(LANES)):
            stopped += status[g * LANES + k, STATUS.stopped]
        if it == 0 and stopped == 0:
            gam = gamma[g, SYSTEM.damping]
            own = stages.whole(nn, ne, nv)
            s = 0  # steps whose forces are done
            a = h  # the launch starts with a half step to t + dt/2, as after a record
            t_pos = step0 * dt + h
            after_forces = 0  # whether this update completes step s (the one the check follows)
            half_done = 0  # whether it is the first half of a step cut at a record
            while True:
                check, spin = stages.kinematic_update(g, a, x, v, q, w, own, LANES)
                waveforms_at(g, t_pos, wav, tab, wv)
                stages.prescribed_values(g, t_pos, n_con, con_i, con_f, wv, wv, sampled_drive, x, q, own, LANES)
                if after_forces != 0:
                    bad = stages.unstable(check, spin)
                    if bad.max() > 0.0:  # stop the group, remember which systems and when
                        for k in ti.static(range(LANES)):
                            if bad[k] > 0.0:
                                status[g * LANES + k, STATUS.stopped] = 1
                                status[g * LANES + k, STATUS.step] = s - 1
                        break
                    if s % rec_every == 0:
                        stages.record(g, s // rec_every - 1, rec_q, x, v, q, rec_x, rec_v, rec_qq, own, LANES)
                if s == n_steps:  # a launch ends on a whole step
                    break
                if half_done != 0:  # the second half of the step cut at a record
                    a = h
                    t_pos = (step0 + s) * dt + h
                    half_done = 0
                    after_forces = 0
                    continue
                t_half = (step0 + (s + 0.5)) * dt
                waveforms_at(g, t_half, wav, tab, wv)
                stages.damping_forces(g, gam, mass, v, force, own, LANES)
                stages.strains_and_internal_forces(g, gam, drag, elem_rod, ep, x, v, q, w, force, torque, length, dil,
                                                   own, False, LANES)
                stages.bending_and_twisting_couples(g, vor_left, elem_rod, vp, x, q, torque, length, own, False, LANES)
                stages.point_forces(g, t_half, n_frc, frc_i, frc_f, wv, wv, sampled_drive, force, own, LANES)
                stages.joint_forces(g, t_half, n_jnt, jnt_i, jnt_f, wv, wv, sampled_drive, x, v, q, w, force, torque, LANES)
                stages.muscle_forces(g, t_half, n_mus, mus_i, mus_f, wv, wv, sampled_drive, elem_rod, ep, x, q, length, force,
                                     torque, LANES)
                stages.contact_forces(g, n_cnt, cnt_i, cnt_f, elem_rod, ep, x, v, length, force, LANES)
                stages.dynamic_update(g, dt, inv_mass, ep, force, torque, dil, v, w, own, LANES)
                stages.stokes_spheres(g, dt, n_sph, sph_i, sph_f, inv_mass, ep, dil, v, w, own, LANES)
                stages.prescribed_rates(g, t_half, n_con, con_i, con_f, wv, wv, sampled_drive, v, w, own, LANES)
                s += 1
                after_forces = 1
                a = dt  # straight on to t + dt/2, or a half step where a record is due or the launch ends
                t_pos = (step0 + s) * dt + h
                if s % rec_every == 0 or s == n_steps:
                    a = h
                    t_pos = (step0 + s) * dt
                    half_done = 1


def to_lanes(a: np.ndarray) -> np.ndarray:
    """(B, ...) float64, B a multiple of LANES -> (B / LANES, ..., LANES): lane k of group g is system g LANES + k."""
    b = a.shape[0]
    return np.ascontiguousarray(np.moveaxis(a.reshape(b // LANES, LANES, *a.shape[1:]), 1, -1))


def from_lanes(a: np.ndarray) -> np.ndarray:
    """The inverse of to_lanes."""
    return np.moveaxis(a, -1, 1).reshape(a.shape[0] * LANES, *a.shape[1:-1])


def supports(model: Model) -> bool:
    """Whether the lane step models everything in `model`: every feature a Model has."""
    return isinstance(model, Model)


def pays(batch: int) -> bool:
    """Whether a batch of this many systems is large enough for the automatic choice of the lane
    kernel (simulator.Simulator, and the sweep's cost model): at least one whole group."""
    return batch >= LANES


class Workspace:
    """The arrays that `advance` reads or writes at every element of every step, as Taichi fields
    of one size class (workspace.py says why): groups, nodes (elements, Voronoi regions) and
    waveforms of the systems, each rounded up by workspace.capacity."""

    def __init__(self, groups: int, size: int, waves: int):
        vec = lambda *shape: ti.Vector.field(LANES, ti.f64, shape=(groups, size, *shape))
        self.mass, self.inv_mass, self.length, self.dil = vec(), vec(), vec(), vec()
        self.ep, self.vp = vec(ELEMENT.count), vec(VORONOI.count)
        self.x, self.v, self.force = vec(3), vec(3), vec(3)
        self.q, self.w, self.torque = vec(9), vec(3), vec(3)
        self.elem_rod, self.vor_left = ti.field(ti.i32, shape=size), ti.field(ti.i32, shape=size)
        self.wv = ti.field(ti.f64, shape=(groups * LANES, waves, 2))
        self.owner = None


class LaneBatch:
    """A Model's static arrays in lanes, padded to whole groups of LANES systems (the last system
    repeated), and launches of `advance` on a State in the Model's layout."""

    def __init__(self, model: Model):
        self.model = model
        b = model.batch
        self.take = np.r_[np.arange(b), np.full((-b) % LANES, b - 1)].astype(int)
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
        self.wav = np.ascontiguousarray(np.asarray(model.waveform_params)[self.take])
        self.tab = np.ascontiguousarray(np.asarray(model.waveform_tables)[self.take])
        self.groups = self.mass.shape[0]
        self.counts = (model.n_nodes, model.n_elements, int(np.asarray(model.vor_left).size))
        self.drag = bool(np.any(model.element_params[:, :, ELEMENT.zeta] > 0.0))
        self.vor_left = np.ascontiguousarray(model.vor_left, dtype=np.int32)
        self.elem_rod = np.ascontiguousarray(model.elem_rod, dtype=np.int32)
        assert self.ep.shape[2] == ELEMENT.count and self.vp.shape[2] == VORONOI.count

    def _rows(self, a) -> np.ndarray:
        return to_lanes(np.asarray(a, dtype=np.float64)[self.take])

    def _feature(self, count: int, index, params):
        """(count, int32 index rows, parameter rows in lanes); the Model gives at least one row of each."""
        return int(count), np.ascontiguousarray(index, dtype=np.int32), self._rows(params)

    def _space(self) -> Workspace:
        """The Workspace of this batch's size class, with this batch's static arrays in it."""
        ws = workspace.of_class(Workspace, self.groups, self.counts[0], self.wav.shape[1])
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
        rec_x = np.zeros((g, n_rec, m.n_nodes, 3, LANES))
        rec_v = np.zeros_like(rec_x)
        rec_qq = np.zeros((g, n_rec, m.n_elements, 9, LANES)) if rec_q else np.zeros((1, 1, 1, 9, LANES))
        advance(n_steps, float(state.step), dt, rec_every, int(rec_q), self.drag, g, *self.counts,
                ws.elem_rod, ws.vor_left, ws.mass, ws.inv_mass, ws.ep, ws.vp, self.gamma,
                ws.x, ws.v, ws.q, ws.w, status,
                *self.constraints, *self.forces, *self.spheres, *self.joints, *self.muscles, *self.contacts,
                self.wav, self.tab, ws.wv,
                ws.force, ws.torque, ws.length, ws.dil, rec_x, rec_v, rec_qq)
        n, e = m.n_nodes, m.n_elements
        state.x[...] = from_lanes(workspace.unload(ws.x, g, n))[:b]
        state.v[...] = from_lanes(workspace.unload(ws.v, g, n))[:b]
        state.q[...] = from_lanes(workspace.unload(ws.q, g, e))[:b].reshape(state.q.shape)
        state.w[...] = from_lanes(workspace.unload(ws.w, g, e))[:b]
        state.status[...] = status[:b]
        got = n_steps // rec_every
        rq = from_lanes(rec_qq)[:b, :got].reshape(b, got, m.n_elements, 3, 3) if rec_q else None
        return from_lanes(rec_x)[:b, :got], from_lanes(rec_v)[:b, :got], rq
