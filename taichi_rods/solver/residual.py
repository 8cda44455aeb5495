"""The implicit step's residual: Eqs. S1-S2 with every force of a Model at the end of a step,
built from the Verlet kernel's own stages (kernels.py, stages.py).

A launch evaluates the residual of many copies of the systems at once, each copy at its own
trial rates u (the Newton iterate, or the iterate with one colour of the finite-difference
Jacobian perturbed; implicit.py). For copy b at time t, with c = beta h the scheme's weight of
the new rates (implicit.py), v and omega the trial node velocities and element angular
velocities:

    x = x_hist + c v                                   positions at the end of the step
    Q = exp(-[phi]x) Q_n,  phi = phi_hist + c (omega + phi0 x omega / 2)
                                                       directors on SO(3), phi0 = phi_hist + c omega
    prescribed values at t (ends held or driven)
    F, tau from the stages, as in kernels.advance     damping, S1, S8, S2, point forces,
                                                       joints, muscles (S5-S6), contact (S7)
    S9's drag -c_t v on its node and -c_r omega on its element (sphere_drag: the force that
                                                       stokes_spheres applies by backward Euler)
    R_v = v - v_hist - c F / m,  R_omega = omega - omega_hist - c e J^-1 tau
                                                       on free nodes and elements;
    R = v - v_prescribed, omega - 0                    on prescribed ones.

phi + phi0 x omega / 2 is the inverse of the exponential map's differential, d phi / dt =
omega + phi x omega / 2 + O(phi^2) for Q = exp(-[phi]x) Q_n, to the order the scheme needs.

`iterate` runs each system's Newton iterations of a step in one launch, one system per task:
the residual at the iterate, the solve with its factors (sparse_lu.substitute), the update and
its control (implicit.py's rules, with its limits passed in), until the system's update is
within the tolerance (then its configuration at the end of the step, `settle`), or it wants its
Jacobian formed, or it fails. Its row of `ctl` (layouts.NEWTON) carries it between launches,
and within a launch it lives in local variables. The same kernel, in mode RESIDUAL, evaluates
the residual of every copy (the Jacobian's): one compiled kernel, with the stages inlined once.

Node and element 3-vectors travel together, as (copies, N + E, 3) arrays with the elements
after the nodes: the rates u and their history u_hist (v_hist, omega_hist), the configuration
history p_hist (x_hist, phi_hist) and the residual r. The model's arrays, repeated per copy,
are Taichi ndarrays made once per model (ResidualArrays). Copy k * B + b is system b: the first B
copies are the batch itself, so one set of arrays serves the Newton residual (B copies) and the
Jacobian's (all), whose copy k * B + b takes its rates and history from system b's rows, the
unknowns of colour k moved (mode JACOBIAN).
"""

import numpy as np

from ..runtime.backend import ti
from . import kernels, layout, stages
from . import sparse_lu
from ..model.layouts import (CONSTRAINT, CONSTRAINT_INDEX, CONTACT, CONTACT_INDEX, ELEMENT, FORCE, FORCE_INDEX, JOINT,
                             JOINT_INDEX, MUSCLE, MUSCLE_INDEX, NEWTON, SPHERE, SPHERE_INDEX, SYSTEM, VORONOI)
from ..model.system import Model
from ..model.waveforms import N_PARAMS

vec3 = ti.math.vec3
# a system's NEWTON.status: iterating; its update within NEWTON_TOL; waiting for its Jacobian; failed
RUNNING, DONE, WANTS_JACOBIAN, NOT_FINITE, NOT_CONVERGED = range(5)
# the modes of `iterate`: residuals; the Jacobian's coloured copies; Newton's iterations (the last: a new
# Jacobian after every update)
RESIDUAL, JACOBIAN, ITERATE, ITERATE_NEWTON = range(4)

nd1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
nd2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
nv2 = ti.types.ndarray(dtype=vec3, ndim=2)
nm2 = ti.types.ndarray(dtype=ti.math.mat3, ndim=2)

# the feature groups of a Model: (count attribute, index array, parameter array, their rows)
FEATURES = (("n_constraints", "constraint_index", "constraint_params", CONSTRAINT_INDEX, CONSTRAINT),
            ("n_forces", "force_index", "force_params", FORCE_INDEX, FORCE),
            ("n_spheres", "sphere_index", "sphere_params", SPHERE_INDEX, SPHERE),
            ("n_joints", "joint_index", "joint_params", JOINT_INDEX, JOINT),
            ("n_muscles", "muscle_index", "muscle_params", MUSCLE_INDEX, MUSCLE),
            ("n_contacts", "contact_index", "contact_params", CONTACT_INDEX, CONTACT))
CONTACTS = FEATURES[-1]


@ti.func
def sphere_drag(b, n_sph, sph_i: ti.template(), sph_f: ti.template(), v: ti.template(), w: ti.template(),
                force: ti.template(), torque: ti.template()):
    """Eq. S9 as forces: -6 pi mu R v on the sphere's node, -8 pi mu R^3 omega on its element."""
    for k in range(n_sph):
        node = sph_i[k, SPHERE_INDEX.node]
        el = sph_i[k, SPHERE_INDEX.element]
        if node >= 0:
            force[b, node] = force[b, node] - sph_f[b, k, SPHERE.translational] * v[b, node]
        if el >= 0:
            torque[b, el] = torque[b, el] - sph_f[b, k, SPHERE.rotational] * w[b, el]


@ti.func
def cached_drive(drives: ti.template(), tab: ti.template(), b, w, t):
    """(value, rate) of waveform w of copy b, as the launch evaluated it at t into drives (the
    stages' `drive`; 0 for w < 0): each waveform once per copy, not once per stage that reads it."""
    val, rate = 0.0, 0.0
    if w >= 0:
        val, rate = drives[b, w, 0], drives[b, w, 1]
    return val, rate


@ti.func
def configuration(b, bh, t, c, n_n, n_e, n_con, con_i: ti.template(), con_f: ti.template(), drives: ti.template(),
                  tab: ti.template(), u: ti.template(), p_hist: ti.template(), q_n: ti.template(), x: ti.template(),
                  q: ti.template(), own: ti.template()):
    """The positions and directors at the end of the step from the rates u of copy b, whose
    history is row bh (the module docstring's first three lines)."""
    for i in range(n_n):
        x[b, i] = p_hist[bh, i] + c * u[b, i]
    for e in range(n_e):
        om = u[b, n_n + e]
        phi_h = p_hist[bh, n_n + e]
        phi0 = phi_h + c * om
        turn = stages.rotation(phi_h + c * (om + 0.5 * phi0.cross(om)), 1)
        stages.set9(q, b, e, stages.matmul(turn, stages.get9(q_n, bh, e, 1)), 1)
    stages.prescribed_values(b, t, n_con, con_i, con_f, drives, tab, cached_drive, x, q, own, 1)


class ResidualArrays:
    """The residual kernel's per-model arrays, each system's rows repeated `copies` times (copy
    k * B + b is system b), as Taichi ndarrays made once per stepper, and its scratch arrays.
    `held` (B, pairs) holds each contact pair's H(eps) of Eq. S7 over a step (contact_sets).
    (Taichi ndarrays cost less to pass than numpy arrays, and a kernel that takes them compiles
    once for every shape, where one that takes fields compiles once per set of fields.)"""

    def __init__(self, m: Model, copies: int, colour: np.ndarray):
        rep = (lambda a: np.concatenate([a] * copies, axis=0))
        free_node, free_element = np.ones(m.n_nodes), np.ones(m.n_elements)
        for row in m.constraint_index[: m.n_constraints]:
            if row[CONSTRAINT_INDEX.node] >= 0:
                free_node[row[CONSTRAINT_INDEX.node]] = 0.0
            if row[CONSTRAINT_INDEX.element] >= 0:
                free_element[row[CONSTRAINT_INDEX.element]] = 0.0
        elem_rod, ep = _ndarray(m.elem_rod.astype(np.int32)), _ndarray(rep(m.element_params))
        self.head = (elem_rod, _ndarray(m.vor_left.astype(np.int32)), _ndarray(free_node), _ndarray(free_element),
                     _ndarray(rep(m.node_mass)), ep, _ndarray(rep(m.voronoi_params)), _ndarray(rep(m.system_params)))
        self.colour = _ndarray(colour.astype(np.int32))  # the Jacobian's colour of each unknown (jacobian.Pattern)
        features = []
        for count, idx, params, _, _ in FEATURES:
            features += [int(getattr(m, count)), _ndarray(getattr(m, idx).astype(np.int32)),
                         _ndarray(rep(getattr(m, params)))]
        self.features = (*features, _ndarray(rep(m.waveform_params)), _ndarray(rep(m.waveform_tables)))
        bc, n, e = m.batch * copies, m.n_nodes, m.n_elements
        vector = (lambda count: ti.ndarray(vec3, shape=(bc, count)))
        self.scratch = (vector(n), vector(e), vector(n), vector(e), ti.ndarray(ti.f64, shape=(bc, e)),
                        ti.ndarray(ti.f64, shape=(bc, e)), vector(n), vector(e), vector(n + e),
                        ti.ndarray(ti.f64, shape=(bc, m.waveform_params.shape[1], 2)))
        rows = m.contact_index[: m.n_contacts]
        pairs = int(((rows[:, CONTACT_INDEX.a_hi] - rows[:, CONTACT_INDEX.a_lo])
                     * (rows[:, CONTACT_INDEX.b_hi] - rows[:, CONTACT_INDEX.b_lo])).sum())
        self.held = ti.ndarray(ti.f64, shape=(m.batch, max(pairs, 1)))  # contact_sets: H(eps) per pair
        at = 3 * FEATURES.index(CONTACTS)
        # stages.contact_set's model arguments: contacts, their index rows, element rods and parameters
        self.contact_args = (*self.features[at: at + 2], elem_rod, ep)
        # mode RESIDUAL reads none of ITERATE's arrays; these stand in for them, of the same kinds
        # (numpy or Taichi), so that both modes are one compiled kernel
        none3 = np.zeros((1, 1, 3))
        self._no_limits, self._no_delta = np.zeros(5), np.zeros((1, 1))
        self._no_newton = (np.zeros((1, 1)), none3, none3, none3, np.zeros((1, NEWTON.count), np.int32), np.zeros(1),
                           *(_ndarray(np.zeros(1, np.int32)) for _ in range(4)), _ndarray(np.zeros(1)),
                           _ndarray(np.zeros(1)))

    def evaluate(self, t: float, c: float, u, u_hist, p_hist, q_n, r, x, q) -> None:
        """The residual of the first u.shape[0] copies at rates u, into r, x, q, with the contact
        pairs `held` as the last contact_sets() or settle() left them."""
        iterate(RESIDUAL, t, c, self._no_limits, *self.head, *self.features, *self.scratch, self.colour,
                self._no_delta, u, u_hist, p_hist, q_n, r, x, q, self.held, *self._no_newton)

    def evaluate_coloured(self, t: float, c: float, u, delta, u_hist, p_hist, q_n, r, x, q) -> None:
        """The residual of every coloured copy k * B + b of the B systems, at the rates u (B, N +
        E, 3) with the unknowns of colour k moved by delta (B, n), into r, x, q (k * B + b rows)."""
        iterate(JACOBIAN, t, c, self._no_limits, *self.head, *self.features, *self.scratch, self.colour,
                np.ascontiguousarray(delta), u, u_hist, p_hist, q_n, r, x, q, self.held, *self._no_newton)

    def iterate(self, t: float, c: float, newton: bool, limits: tuple, u, u_hist, p_hist, q_n, r, x, q,
                newton_arrays: tuple, lu_arrays: tuple) -> None:
        """Each system's Newton iterations from its row of ctl (the module docstring); limits:
        (tolerance, iterations, iterations with cuts, largest update, slow contraction) as in
        implicit.py; newton_arrays: (scale (B, n), before, du (B, N + E, 3), psi (B, E, 3), ctl
        (B, NEWTON.count), last (B,)), lu_arrays: sparse_lu.Factors.kernel_arrays; newton: a new
        Jacobian wanted after every update."""
        iterate(ITERATE_NEWTON if newton else ITERATE, t, c, np.asarray(limits, dtype=np.float64), *self.head,
                *self.features, *self.scratch, self.colour, self._no_delta, u, u_hist, p_hist, q_n, r, x, q,
                self.held, *newton_arrays, *lu_arrays)

    def hold_contacts(self, x) -> None:
        """`held`: which contact pairs of each system touch (Eq. S7's H) at the positions x (B, N, 3)."""
        contact_sets(x.shape[0], *self.contact_args, x, self.held)


def _ndarray(a: np.ndarray):
    """a as a Taichi ndarray of its dtype (float64 or int32)."""
    a = np.ascontiguousarray(a)
    out = ti.ndarray(ti.i32 if a.dtype == np.int32 else ti.f64, shape=a.shape)
    out.from_numpy(a)
    return out


@ti.func
def copy_residual(b, bh, t, c, n_n, n_e, n_v, elem_rod: ti.template(), vor_left: ti.template(),
                  free_node: ti.template(), free_element: ti.template(), mass: ti.template(), ep: ti.template(),
                  vp: ti.template(), sysp: ti.template(), n_con, con_i: ti.template(), con_f: ti.template(), n_frc,
                  frc_i: ti.template(), frc_f: ti.template(), n_sph, sph_i: ti.template(), sph_f: ti.template(), n_jnt,
                  jnt_i: ti.template(), jnt_f: ti.template(), n_mus, mus_i: ti.template(), mus_f: ti.template(), n_cnt,
                  cnt_i: ti.template(), cnt_f: ti.template(), drives: ti.template(), tab: ti.template(),
                  v: ti.template(), w: ti.template(), force: ti.template(), torque: ti.template(),
                  length: ti.template(), dil: ti.template(), v_pre: ti.template(), w_pre: ti.template(),
                  u: ti.template(), u_hist: ti.template(), p_hist: ti.template(), q_n: ti.template(),
                  r: ti.template(), x: ti.template(), q: ti.template(), held: ti.template()):
    """The residual r of copy b at its rates u, its history row bh, and the positions x and
    directors q they give (the module docstring); n_n nodes, n_e elements, n_v Voronoi regions
    per copy."""
    own = stages.whole(n_n, n_e, n_v)
    configuration(b, bh, t, c, n_n, n_e, n_con, con_i, con_f, drives, tab, u, p_hist, q_n, x, q, own)
    for i in range(n_n):
        v[b, i] = u[b, i]
        v_pre[b, i] = u[b, i]
    for e in range(n_e):
        w[b, e] = u[b, n_n + e]
        w_pre[b, e] = u[b, n_n + e]
    stages.prescribed_rates(b, t, n_con, con_i, con_f, drives, tab, cached_drive, v_pre, w_pre, own, 1)
    gamma = sysp[b, SYSTEM.damping]
    stages.damping_forces(b, gamma, mass, v, force, own, 1)
    stages.strains_and_internal_forces(b, gamma, True, elem_rod, ep, x, v, q, w, force, torque, length, dil, own,
                                       False, 1)
    stages.bending_and_twisting_couples(b, vor_left, elem_rod, vp, x, q, torque, length, own, False, 1)
    stages.point_forces(b, t, n_frc, frc_i, frc_f, drives, tab, cached_drive, force, own, 1)
    stages.joint_forces(b, t, n_jnt, jnt_i, jnt_f, drives, tab, cached_drive, x, v, q, w, force, torque, 1)
    stages.muscle_forces(b, t, n_mus, mus_i, mus_f, drives, tab, cached_drive, elem_rod, ep, x, q, length,
                         force, torque, 1)
    stages.contact_forces(b, n_cnt, cnt_i, cnt_f, elem_rod, ep, x, v, length, force, 1, True, held)
    sphere_drag(b, n_sph, sph_i, sph_f, v, w, force, torque)
    for i in range(n_n):
        free = free_node[i]
        r[b, i] = (free * (v[b, i] - u_hist[bh, i] - (c / mass[b, i]) * force[b, i])
                   + (1.0 - free) * (v[b, i] - v_pre[b, i]))
    for e in range(n_e):
        free = free_element[e]
        inv_j = ti.Vector(stages.columns(ep, b, e, ELEMENT.inv_j, 3))
        r[b, n_n + e] = (free * (w[b, e] - u_hist[bh, n_n + e] - (c * dil[b, e]) * torque[b, e] * inv_j)
                         + (1.0 - free) * (w[b, e] - w_pre[b, e]))


@ti.func
def settle(b, t, c, n_n, n_e, n_con, con_i: ti.template(), con_f: ti.template(), drives: ti.template(),
           tab: ti.template(), n_cnt, cnt_i: ti.template(), elem_rod: ti.template(), ep: ti.template(),
           u: ti.template(), p_hist: ti.template(), q_n: ti.template(), x: ti.template(), q: ti.template(),
           psi: ti.template(), held: ti.template()):
    """The end of system b's step: its positions x and directors q from its rates u, psi with
    exp(-[psi]x) Q = Q_n element by element (stages.rotation_log: the turn back that the next
    step's history needs), and the contact pairs held over the next step at x."""
    configuration(b, b, t, c, n_n, n_e, n_con, con_i, con_f, drives, tab, u, p_hist, q_n, x, q,
                  stages.whole(n_n, n_e, 0))
    for e in range(n_e):
        m = stages.times_transpose(stages.get9(q_n, b, e, 1), stages.get9(q, b, e, 1))
        stages.set3(psi, b, e, stages.rotation_log(m, 1), 1)
    stages.contact_set(b, n_cnt, cnt_i, elem_rod, ep, x, held)


@ti.kernel
def iterate(
    mode: ti.i32, t: ti.f64, c: ti.f64, limits: nd1,
    elem_rod: ni1, vor_left: ni1, free_node: nd1, free_element: nd1,
    mass: nd2, ep: nd3, vp: nd3, sysp: nd2,
    n_con: ti.i32, con_i: ni2, con_f: nd3,
    n_frc: ti.i32, frc_i: ni2, frc_f: nd3,
    n_sph: ti.i32, sph_i: ni2, sph_f: nd3,
    n_jnt: ti.i32, jnt_i: ni2, jnt_f: nd3,
    n_mus: ti.i32, mus_i: ni2, mus_f: nd3,
    n_cnt: ti.i32, cnt_i: ni2, cnt_f: nd3,
    wav: nd3, tab: nd3,
    v: nv2, w: nv2, force: nv2, torque: nv2, length: nd2, dil: nd2, v_pre: nv2, w_pre: nv2, rates: nv2,
    drives: nd3, colour: ni1, delta: nd2,
    u: nv2, u_hist: nv2, p_hist: nv2, q_n: nm2, r: nv2, x: nv2, q: nm2, held: nd2,
    scale: nd2, before: nv2, du: nv2, psi: nv2, ctl: ni2, last: nd1,
    order: ni1, ptr: ni1, col: ni1, diag: ni1, f: nd1, z: nd1,
):
    """Mode RESIDUAL: the residual r of each of the n_b copies at its rates u, and the positions
    x and directors q they give. Mode JACOBIAN: the same for the coloured copies of the systems
    (the module docstring), u and the history B rows. Mode ITERATE: each system's Newton
    iterations from its row of ctl, u its iterate (the module docstring; the rules are
    implicit.py's), with limits (tolerance, iterations, iterations with cuts, largest update,
    slow contraction)."""
    n_b, n_hist, n_n, n_e, n_v = r.shape[0], u.shape[0], free_node.shape[0], free_element.shape[0], vp.shape[1]
    n_u = n_n + n_e
    tol, max_iterations, max_iterations_with_cuts = limits[0], ti.cast(limits[1], ti.i32), ti.cast(limits[2], ti.i32)
    max_move, slow_contraction = limits[3], limits[4]
    # a task per copy (layout.py: Taichi's CPU backend hands its threads CPU_BLOCK iterations at a time)
    for b, it in ti.ndrange(n_b, ti.static(layout.iterations_per_system())):
        if it == 0:
            for k in range(wav.shape[1]):  # the copy's waveforms at t, for cached_drive
                value = kernels.waveform(wav, tab, b, k, t)
                drives[b, k, 0], drives[b, k, 1] = value[0], value[1]
            # the system's Newton row, in locals over the launch (stored back at its end)
            status, has_residual, fresh, made_before, wants = RUNNING, 0, 0, 0, 0
            its, cuts, evaluations, entity = 0, 0, 0, 0
            size_last = 0.0
            if mode >= ITERATE:  # (ctl has a row per system only when iterating)
                status, has_residual = ctl[b, NEWTON.status], ctl[b, NEWTON.has_residual]
                fresh, made_before = ctl[b, NEWTON.fresh], ctl[b, NEWTON.made_before]
                wants, its = ctl[b, NEWTON.wants_jacobian], ctl[b, NEWTON.iterations]
                cuts = ctl[b, NEWTON.cut_iterations]
                evaluations, entity, size_last = ctl[b, NEWTON.evaluations], ctl[b, NEWTON.entity], last[b]
            going = ti.select(status == RUNNING, 1, 0)
            bh = b % n_hist  # the copy's system (its history and rates)
            while going != 0:
                if mode < ITERATE or has_residual == 0:
                    k = -1
                    if mode == JACOBIAN:
                        k = b // n_hist  # the colour this copy moves
                    for i in range(n_n + n_e):
                        rate = u[bh, i]
                        for d in ti.static(range(3)):
                            if colour[3 * i + d] == k:
                                rate[d] += delta[bh, 3 * i + d]
                        rates[b, i] = rate
                    copy_residual(b, bh, t, c, n_n, n_e, n_v, elem_rod, vor_left, free_node, free_element, mass, ep,
                                  vp, sysp, n_con, con_i, con_f, n_frc, frc_i, frc_f, n_sph, sph_i, sph_f, n_jnt,
                                  jnt_i, jnt_f, n_mus, mus_i, mus_f, n_cnt, cnt_i, cnt_f, drives, tab, v, w, force,
                                  torque, length, dil, v_pre, w_pre, rates, u_hist, p_hist, q_n, r, x, q, held)
                    if mode < ITERATE:
                        going = 0
                    else:
                        evaluations += 1
                        has_residual = 1
                        bad = -1
                        for i in range(n_u):
                            if bad < 0 and not (ti.abs(r[b, i]) < ti.math.inf).all():
                                bad = i
                        if bad >= 0:
                            status, entity, going = NOT_FINITE, bad, 0
                if going != 0:
                    if its - cuts >= max_iterations or its >= max_iterations_with_cuts:
                        worst, at = -1.0, 0
                        for i in range(n_u):
                            for d in ti.static(range(3)):
                                a = ti.abs(du[b, i][d]) / scale[b, 3 * i + d]
                                if a > worst:
                                    worst, at = a, i
                        status, entity, going = NOT_CONVERGED, at, 0
                    elif wants != 0:
                        status, going = WANTS_JACOBIAN, 0
                    else:
                        sparse_lu.substitute(b, r, order, ptr, col, diag, f, z, du)
                        size = 0.0
                        for i in range(n_u):
                            for d in ti.static(range(3)):
                                size = ti.max(size, c * ti.abs(du[b, i][d]) / scale[b, 3 * i + d])
                        if size > max_move:  # cut to max_move
                            for i in range(n_u):
                                du[b, i] = du[b, i] * (max_move / size)
                            cuts += 1
                        its += 1
                        if size > size_last and fresh == 0:
                            # grew on a Jacobian not formed here: not taken; a new Jacobian at the iterate
                            # before (diverging on an old one), or here if the old one is that iterate's
                            if made_before == 0:
                                for i in range(n_u):
                                    u[b, i] = before[b, i]
                                has_residual = 0
                            size_last = ti.math.inf
                            wants = 1
                        else:
                            made_before, fresh, has_residual = fresh, 0, 0
                            for i in range(n_u):
                                before[b, i] = u[b, i]
                                u[b, i] = u[b, i] - du[b, i]
                            if size <= tol:
                                status, going = DONE, 0
                                settle(b, t, c, n_n, n_e, n_con, con_i, con_f, drives, tab, n_cnt, cnt_i, elem_rod,
                                       ep, u, p_hist, q_n, x, q, psi, held)
                            else:
                                if size > slow_contraction * size_last or mode == ITERATE_NEWTON:
                                    wants = 1
                                size_last = size
            if mode >= ITERATE:
                ctl[b, NEWTON.status], ctl[b, NEWTON.has_residual] = status, has_residual
                ctl[b, NEWTON.fresh], ctl[b, NEWTON.made_before] = fresh, made_before
                ctl[b, NEWTON.wants_jacobian], ctl[b, NEWTON.iterations] = wants, its
                ctl[b, NEWTON.cut_iterations] = cuts
                ctl[b, NEWTON.evaluations], ctl[b, NEWTON.entity], last[b] = evaluations, entity, size_last


@ti.kernel
def contact_sets(n_b: ti.i32, n_cnt: ti.i32, cnt_i: ni2, elem_rod: ni1, ep: nd3, x: nv2, held: nd2):
    """stages.contact_set of each of the n_b systems at the positions x."""
    for b, it in ti.ndrange(n_b, ti.static(layout.iterations_per_system())):  # a task per system (layout.py)
        if it == 0:
            stages.contact_set(b, n_cnt, cnt_i, elem_rod, ep, x, held)
