"""The fused time step: position Verlet of Eqs. S1-S2 (Ref. 4 discretisation), many steps and
every system of a batch in one kernel launch.

The outermost loop runs over the systems of the batch and the parts of each system (Taichi
parallelises it); each thread advances its system, or its part of one (partition.py), through
`n_steps` steps, writing sampled records, so Python is only touched once per launch. One step
(PyElastica's ordering of the same scheme), each stage a `ti.func` of stages.py at width 1
(inlined into the kernel's loop body; lanes.py runs the same stages at the width of its lanes):

1. kinematic_update: x += dt/2 v; Q = exp(-dt/2 [omega]x) Q; t += dt/2; prescribed_values
   (step 4 of one step and step 1 of the next are fused into one full step between records)
2. forces and torques at t + dt/2:
   damping_forces                -gamma m v
   strains_and_internal_forces   Delta^h(Q^T S (sigma - sigma0) / e)                        (S1)
     with slender_body_drag      -zeta_perp l (I - t t / 2) v                               (S8)
     and element_couples         (Q t x S sigma) l0 + (J omega / e) x omega
                                 + J omega de/dt / e^2 - gamma J omega                      (S2)
   bending_and_twisting_couples  Delta^h(B kappa / eps^3) + A^h(kappa x B kappa / eps^3 D0) (S2)
   point_forces, then joint_forces, muscle_forces (S5-S6), contact_forces (S7)
3. dynamic_update: v += dt F / m; omega += dt e J^-1 tau; stokes_spheres (S9) as implicit
   drag; prescribed_rates
4. kinematic_update: x += dt/2 v; Q = exp(-dt/2 [omega]x) Q; t += dt/2; prescribed_values

Time is (step0 + s + 1/2) dt for the forces and step dt (+ dt/2) for the prescribed values, with
step0 the run's step count at the launch's start (a float64, exact to 2^53): it depends on the
step alone, and a launch starts with the same half step and the same expression for its time as
the step after a record in the middle of a launch, so a run cut into launches at its records
gives the bits of one launch, however it is cut.

The kernel takes flat arguments in groups, one per feature; `launch` takes the groups as the
named tuples at the end of this file. (Taichi kernels take scalars, ndarrays and structs of
scalars; Taichi 1.7's argument packs, which can hold ndarrays, are missing from its fork
quadrants, and quadrants' dataclass arguments from Taichi.)
"""

from typing import NamedTuple

import numpy as np

from . import stages, workspace
from ..runtime.backend import ti
from .layout import iterations_per_system
from ..model.layouts import ELEMENT, PART, STATUS, SYSTEM, VORONOI
from ..model.waveforms import (AMPLITUDE, FREQUENCY, KIND, N_PARAMS, OFFSET, PHASE, PI, PULSE_COUNT, PULSE_FREQUENCY,
                        PULSE_PEAK, PULSE_RAMP, PULSE_REST, PULSE_START, PULSE_WIDTH, PULSES, SINE, TABLE,
                        TABLE_COUNT, TABLE_START, TABLE_STEP, TRIANGLE, TWO_PI)

vec3 = ti.math.vec3
mat3 = ti.math.mat3

nd1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
nv3 = ti.types.ndarray(dtype=vec3, ndim=3)
nm3 = ti.types.ndarray(dtype=mat3, ndim=3)


@ti.func
def sine(row, t):
    """offset + amplitude sin(2 pi f t + phase) and its rate."""
    arg = TWO_PI * row[FREQUENCY] * t + row[PHASE]
    return row[OFFSET] + row[AMPLITUDE] * ti.sin(arg), row[AMPLITUDE] * TWO_PI * row[FREQUENCY] * ti.cos(arg)


@ti.func
def triangle(row, t):
    """offset + amplitude tri(f t + phase / 2 pi) and its rate (waveforms.Triangle)."""
    u = row[FREQUENCY] * t + row[PHASE] / TWO_PI
    u = u - ti.floor(u)
    tri = 4.0 * u
    slope = 4.0
    if u >= 0.75:
        tri = 4.0 * u - 4.0
    elif u >= 0.25:
        tri = 2.0 - 4.0 * u
        slope = -4.0
    return row[OFFSET] + row[AMPLITUDE] * tri, row[AMPLITUDE] * row[FREQUENCY] * slope


@ti.func
def tabulated(row, tab: ti.template(), b, w, t):
    """Linear interpolation of the samples tab[b, w, :], held constant outside them, and its rate."""
    step = row[TABLE_STEP]
    n = ti.cast(row[TABLE_COUNT], ti.i32)
    val = 0.0
    rate = 0.0
    s = (t - row[TABLE_START]) / step
    if s <= 0.0:
        val = tab[b, w, 0]
    elif s >= n - 1.0:
        val = tab[b, w, n - 1]
    else:
        k = ti.cast(ti.floor(s), ti.i32)
        a = s - k
        slope = (tab[b, w, k + 1] - tab[b, w, k]) / step
        val = tab[b, w, k] + a * (tab[b, w, k + 1] - tab[b, w, k])
        rate = slope
    return val, rate


@ti.func
def pulse_train(row, t):
    """Eq. S6: rest ramp(t) + peak sum_n exp(-C (t - start - (n - 1/2) / f)^2) and its rate, the
    sum over the pulses within reach of t (exp(-C d^2) > e^-40)."""
    f = row[PULSE_FREQUENCY]
    c = row[PULSE_WIDTH]
    n_p = ti.cast(row[PULSE_COUNT], ti.i32)
    tt = t - row[PULSE_START]
    reach = ti.cast(ti.ceil(ti.sqrt(40.0 / c) * f), ti.i32) + 1
    centre = ti.cast(ti.floor(tt * f + 0.5), ti.i32)
    acc = 0.0
    dacc = 0.0
    for j in range(centre - reach, centre + reach + 1):
        if j >= 1 and (n_p <= 0 or j <= n_p):
            d = tt - (j - 0.5) / f
            g = ti.exp(-c * d * d)
            acc += g
            dacc += -2.0 * c * d * g
    ramp = 1.0
    ramp_rate = 0.0
    ramp_s = row[PULSE_RAMP]
    if ramp_s > 0.0 and t < ramp_s:
        u = ti.max(t, 0.0) / ramp_s
        ramp = 0.5 * (1.0 - ti.cos(PI * u))
        ramp_rate = 0.5 * PI / ramp_s * ti.sin(PI * u)
    return row[PULSE_REST] * ramp + row[PULSE_PEAK] * acc, row[PULSE_REST] * ramp_rate + row[PULSE_PEAK] * dacc


@ti.func
def waveform(wav: ti.template(), tab: ti.template(), b, w, t):
    """(value, rate, 0) of waveform w of system b at time t (0 for w < 0 and for ZERO), from its
    parameter row; the kinds and their columns are named in waveforms.py."""
    val = 0.0
    rate = 0.0
    if w >= 0:
        # the whole row, before the branch: reading each kind's columns inside its branch instead
        # rounds the sine's rate differently (by an ulp), as LLVM orders the arithmetic by the loads
        row = ti.Vector([wav[b, w, c] for c in ti.static(range(N_PARAMS))])
        kind = ti.cast(row[KIND], ti.i32)
        if kind == SINE:
            val, rate = sine(row, t)
        elif kind == TRIANGLE:
            val, rate = triangle(row, t)
        elif kind == TABLE:
            val, rate = tabulated(row, tab, b, w, t)
        elif kind == PULSES:
            val, rate = pulse_train(row, t)
    return vec3(val, rate, 0.0)


@ti.func
def waveform_drive(wav: ti.template(), tab: ti.template(), b, w, t):
    """(value, rate) of waveform w of system b at time t: the stages' `drive` (stages.py)."""
    r = waveform(wav, tab, b, w, t)
    return r[0], r[1]


# -- the parts of a system ---------------------------------------------------------------------
LINE = 16  # int32 or 8 float64 entries apart: one 64-byte cache line per thread's slot
ARRIVED = 0  # the column of a system's barrier counter; thread p's own slot is column LINE (p + 1)


@ti.func
def barrier(sync: ti.template(), b, p, n_parts, count):
    """Wait until all n_parts threads of system b have arrived here for the count-th time in this
    launch (sync[b, ARRIVED] starts at 0 each launch); a no-op for an unsplit system.

    Arrival is an atomic add on the shared counter. The wait reads the counter with a plain load,
    so the waiting thread does not keep taking the cache line from the ones still arriving; an
    atomic on the thread's own line each round keeps the load in the loop. Taichi's atomics are
    sequentially consistent, so no load or store moves across the barrier.
    """
    if n_parts > 1:
        ti.atomic_add(sync[b, ARRIVED], 1)
        while sync[b, ARRIVED] < n_parts * count:
            ti.atomic_add(sync[b, LINE * (p + 1)], 1)



# -- the kernel --------------------------------------------------------------------------------
@ti.kernel
def advance(
    n_steps: ti.i32, step0: ti.f64, dt: ti.f64, rec_every: ti.i32, rec_q: ti.i32,
    elem_rod: ti.template(), vor_left: ti.template(), mass: ti.template(), inv_mass: ti.template(),
    ep: ti.template(), vp: ti.template(), sysp: nd2,
    x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template(), status: ni2,
    n_con: ti.i32, con_i: ni2, con_f: nd3,
    n_frc: ti.i32, frc_i: ni2, frc_f: nd3,
    n_sph: ti.i32, sph_i: ni2, sph_f: nd3,
    n_jnt: ti.i32, jnt_i: ni2, jnt_f: nd3,
    n_mus: ti.i32, mus_i: ni2, mus_f: nd3,
    n_cnt: ti.i32, cnt_i: ni2, cnt_f: nd3,
    wav: nd3, tab: nd3,
    force: ti.template(), torque: ti.template(), length: ti.template(), dil: ti.template(),
    rec_x: nv3, rec_v: nv3, rec_qq: nm3,
    n_parts: ti.i32, part_i: ni2, sync: ni2, part_check: nd2, split: ti.template(), present: ti.template(),
):
    """n_steps steps of every system from step step0, recording every rec_every steps. The
    arguments in groups, as `launch` passes them: the launch; Rods; the State; one Feature
    each for prescribed ends, point forces, Stokes spheres, joints, muscles and contacts;
    Waveforms; Scratch; Samples; Parts; the features compiled in (stages.present). Rods, the
    State's x, v, q, w and Scratch are the fields of a Workspace (its size class may hold more
    systems and nodes than the batch: status has the batch's rows)."""
    n_b = status.shape[0]
    h = 0.5 * dt
    # Global arrays are updated with plain assignments, never `+=`: inside a parallel loop Taichi
    # turns augmented assignments into atomics, which cost more than the arithmetic here.
    # Taichi's CPU backend hands a parallel loop to its threads in blocks of CPU_BLOCK iterations
    # (block_dim only applies on GPUs), so a plain loop over a batch of up to CPU_BLOCK systems
    # would run on one thread. Each (system, part) is therefore given a whole block of loop
    # iterations, of which the first does the work: every part of every system becomes its own
    # task. On a GPU each system is one iteration, one thread, and is never split (layout.py says why).
    #
    # A system split into n_parts > 1 (simulator.py does so only when there are threads to spare,
    # so that all its parts run at once) is advanced by n_parts threads in step, each on its own
    # nodes, elements and Voronoi regions. Within a step they read each other's entries only
    # while no one writes them: forces from the state (reading the neighbours' boundary nodes and
    # elements, writing only their own force and torque entries), a barrier, the joint, muscle
    # and contact forces (part 0 alone, then a barrier), the update of their own state, a barrier.
    for b, p, it in ti.ndrange(n_b, n_parts, ti.static(iterations_per_system())):
        gamma = sysp[b, SYSTEM.damping]
        own = stages.Part(part_i[p, PART.n_lo], part_i[p, PART.n_hi], part_i[p, PART.e_lo], part_i[p, PART.e_hi],
                          part_i[p, PART.e_ext], part_i[p, PART.k_lo], part_i[p, PART.k_hi])
        extras = n_jnt + n_mus + n_cnt > 0
        passed = 0  # barriers passed in this launch
        if it == 0 and status[b, STATUS.stopped] == 0:
            # 1. first kinematic half step; later steps fuse the two half steps into one
            stages.kinematic_update(b, h, x, v, q, w, own, 1)
            if ti.static(present & stages.CONSTRAINTS):  # at the time after a record
                stages.prescribed_values(b, step0 * dt + h, n_con, con_i, con_f, wav, tab, waveform_drive, x, q, own, 1)
            passed += 1
            barrier(sync, b, p, n_parts, passed)
            for s in range(n_steps):
                t_half = (step0 + (s + 0.5)) * dt
                # 2. forces and torques at t + dt/2
                stages.damping_forces(b, gamma, mass, v, force, own, 1)
                stages.strains_and_internal_forces(b, gamma, True, elem_rod, ep, x, v, q, w, force, torque, length, dil,
                                                   own, split, 1)
                stages.bending_and_twisting_couples(b, vor_left, elem_rod, vp, x, q, torque, length, own, split, 1)
                if ti.static(present & stages.FORCES):
                    stages.point_forces(b, t_half, n_frc, frc_i, frc_f, wav, tab, waveform_drive, force, own, 1)
                passed += 1
                barrier(sync, b, p, n_parts, passed)
                if extras:
                    if p == 0:
                        if ti.static(present & stages.JOINTS):
                            stages.joint_forces(b, t_half, n_jnt, jnt_i, jnt_f, wav, tab, waveform_drive, x, v, q, w,
                                                force, torque, 1)
                        if ti.static(present & stages.MUSCLES):
                            stages.muscle_forces(b, t_half, n_mus, mus_i, mus_f, wav, tab, waveform_drive, elem_rod,
                                                 ep, x, q, length, force, torque, 1)
                        if ti.static(present & stages.CONTACTS):
                            stages.contact_forces(b, n_cnt, cnt_i, cnt_f, elem_rod, ep, x, v, length, force, 1)
                    passed += 1
                    barrier(sync, b, p, n_parts, passed)
                # 3. dynamic step
                stages.dynamic_update(b, dt, inv_mass, ep, force, torque, dil, v, w, own, 1)
                if ti.static(present & stages.SPHERES):
                    stages.stokes_spheres(b, dt, n_sph, sph_i, sph_f, inv_mass, ep, dil, v, w, own, 1)
                if ti.static(present & stages.CONSTRAINTS):
                    stages.prescribed_rates(b, t_half, n_con, con_i, con_f, wav, tab, waveform_drive, v, w, own, 1)
                # 4. kinematic step: a half step to t_(s+1) where a record is due or the launch ends,
                #    else a full step straight to t_(s+1) + dt/2 (identical to two half steps)
                t_next = (step0 + (s + 1)) * dt
                bad = 0.0
                if (s + 1) % rec_every == 0 or s == n_steps - 1:
                    check, spin = stages.kinematic_update(b, h, x, v, q, w, own, 1)
                    bad = stages.unstable(check, spin)
                    if ti.static(present & stages.CONSTRAINTS):
                        stages.prescribed_values(b, t_next, n_con, con_i, con_f, wav, tab, waveform_drive, x, q, own, 1)
                    if (s + 1) % rec_every == 0:
                        stages.record(b, (s + 1) // rec_every - 1, rec_q, x, v, q, rec_x, rec_v, rec_qq, own, 1)
                    if s < n_steps - 1:
                        stages.kinematic_update(b, h, x, v, q, w, own, 1)
                        if ti.static(present & stages.CONSTRAINTS):
                            stages.prescribed_values(b, t_next + h, n_con, con_i, con_f, wav, tab, waveform_drive, x,
                                                     q, own, 1)
                else:
                    check, spin = stages.kinematic_update(b, dt, x, v, q, w, own, 1)
                    bad = stages.unstable(check, spin)
                    if ti.static(present & stages.CONSTRAINTS):
                        stages.prescribed_values(b, t_next + h, n_con, con_i, con_f, wav, tab, waveform_drive, x, q,
                                                 own, 1)
                if n_parts > 1:  # every part must take the same decision below
                    part_check[b, LINE // 2 * p] = bad
                    passed += 1
                    barrier(sync, b, p, n_parts, passed)
                    bad = 0.0
                    for pp in range(n_parts):
                        bad += part_check[b, LINE // 2 * pp]
                if bad > 0.0:  # not finite, or an element turned over a radian: stop this system, remember when
                    if p == 0:
                        status[b, STATUS.stopped] = 1
                        status[b, STATUS.step] = s
                    break


# -- the kernel's arguments, grouped -----------------------------------------------------------
class Rods(NamedTuple):
    """The rods of the batch (from the Model): element -> rod (E,), the element left of each
    Voronoi region (V,), node masses and their reciprocals (B, N), element and Voronoi parameter
    rows (B, E, ELEMENT.count), (B, V, VORONOI.count) and system parameters (B, 4): the damping rate."""
    elem_rod: np.ndarray
    vor_left: np.ndarray
    mass: np.ndarray
    inv_mass: np.ndarray
    element_params: np.ndarray
    voronoi_params: np.ndarray
    system_params: np.ndarray


class Feature(NamedTuple):
    """One kind of constraint or force: how many, their int32 index rows (the same for every system
    of the batch), their float64 parameter rows (B, count, columns); see system.Model."""
    count: int
    index: np.ndarray
    params: np.ndarray


class Waveforms(NamedTuple):
    """Waveform parameter rows (B, W, N_PARAMS) and tabulated samples (B, W, T); waveforms.py."""
    params: np.ndarray
    tables: np.ndarray


class Scratch(NamedTuple):
    """Per-step working arrays (a Workspace's): force (B, N, 3), torque (B, E, 3), element length and
    dilatation (B, E)."""
    force: np.ndarray
    torque: np.ndarray
    length: np.ndarray
    dilatation: np.ndarray


class Samples(NamedTuple):
    """Where records go: positions, velocities (B, R, N, 3), directors (B, R, E, 3, 3)."""
    x: np.ndarray
    v: np.ndarray
    q: np.ndarray


class Parts(NamedTuple):
    """The parts each system is split into (partition.py): count, (count, 7) Part rows, the
    barriers' counters (B, LINE (count + 1)), the instability check's slots (B, LINE / 2 count),
    and whether the system is split (a compile-time switch)."""
    count: int
    rows: np.ndarray
    sync: np.ndarray
    check: np.ndarray
    split: bool


class Workspace:
    """The arrays that `advance` reads or writes at every element of every step (Rods but its
    system parameters, the State's x, v, q, w, Scratch) as Taichi fields of one size class
    (workspace.py says why): systems and nodes (elements, Voronoi regions), each rounded up by
    workspace.capacity."""

    def __init__(self, batch: int, size: int):
        scalar = lambda *shape: ti.field(ti.f64, shape=(batch, size, *shape))
        vector = lambda: ti.Vector.field(3, ti.f64, shape=(batch, size))
        self.elem_rod, self.vor_left = ti.field(ti.i32, shape=size), ti.field(ti.i32, shape=size)
        self.mass, self.inv_mass = scalar(), scalar()
        self.ep, self.vp = scalar(ELEMENT.count), scalar(VORONOI.count)
        self.x, self.v, self.w = vector(), vector(), vector()
        self.q = ti.Matrix.field(3, 3, ti.f64, shape=(batch, size))
        self.force, self.torque = vector(), vector()
        self.length, self.dil = scalar(), scalar()
        self.dil.fill(1.0)
        self.owner = None  # the Rods whose arrays are loaded

    def rods(self, rods: "Rods") -> "Rods":
        """Rods as the kernel takes them: rods' arrays loaded into these fields (unless they are
        the last loaded), the system parameters as they are."""
        if self.owner is not rods:
            workspace.load(self.elem_rod, rods.elem_rod, np.int32)
            workspace.load(self.vor_left, rods.vor_left, np.int32)
            for name, a in (("mass", rods.mass), ("inv_mass", rods.inv_mass), ("ep", rods.element_params),
                            ("vp", rods.voronoi_params)):
                workspace.load(getattr(self, name), a)
            self.owner = rods
        return Rods(self.elem_rod, self.vor_left, self.mass, self.inv_mass, self.ep, self.vp, rods.system_params)


def launch(n_steps: int, step0: float, dt: float, rec_every: int, rec_q: int, rods: Rods, state, *,
           constraints: Feature, forces: Feature, spheres: Feature, joints: Feature, muscles: Feature,
           contacts: Feature, waveforms: Waveforms, samples: Samples, parts: Parts) -> None:
    """One launch of `advance`: n_steps steps from the run's step count step0, recording every
    rec_every steps (directors too if rec_q); `state` (state.State) is advanced in place, through
    the Workspace of its size class (rods: the same object launch after launch, so that its
    arrays are loaded once while no other model uses that Workspace)."""
    b, n, e = state.x.shape[0], state.x.shape[1], state.q.shape[1]
    ws = workspace.of_class(Workspace, b, n)
    for name in ("x", "v", "q", "w"):
        workspace.load(getattr(ws, name), getattr(state, name))
    features = (constraints, forces, spheres, joints, muscles, contacts)
    advance(n_steps, step0, dt, rec_every, rec_q, *ws.rods(rods), ws.x, ws.v, ws.q, ws.w, state.status,
            *constraints, *forces, *spheres, *joints, *muscles, *contacts, *waveforms,
            *Scratch(ws.force, ws.torque, ws.length, ws.dil), *samples, *parts,
            stages.present(*(f.count for f in features)))
    state.x[...] = workspace.unload(ws.x, b, n)
    state.v[...] = workspace.unload(ws.v, b, n)
    state.q[...] = workspace.unload(ws.q, b, e)
    state.w[...] = workspace.unload(ws.w, b, e)
