"""The time step with 8 systems as the SIMD lanes of one float64 vector: kernels.advance's
position Verlet (Eqs. S1-S2), with every feature of a Model.

Every per-element scalar of 8 systems is one `ti.types.vector(8, f64)` and every quantity is laid
out [group][element][component] of such vectors, so that Taichi scalarises the lanes and LLVM's
SLP pass packs them into AVX registers (4 doubles each); the arrays read or written at every
element of every step are Taichi fields (Workspace, workspace.py), not ndarrays, for that packing
to happen. What the scalar kernel branches on becomes a select, or a rare per-lane fix-up: the
series/libm switch of the rotations, the instability check. The waveforms (a few per system) are
evaluated system by system with the production `kernels.waveform` into a scratch array, twice per
step (at the forces' time and at the kinematic update's), and read from there as lanes.

It covers damping, S1, S2, slender body drag (S8), Stokes spheres (S9), held and driven ends,
point forces, spring-damper joints, muscles (S5-S6) and contact (S7): clamped and driven tails,
the frequency response, the bench's batches, and the reduced and full swimmers. Muscles and
contact are the per-system kernel's own stages (stages.py), run at the width of 8 lanes. The step is
kernels.advance's, stage for stage and in the same order (so a run cut into launches at its
records gives the bits of one launch here too); its results agree with kernels.advance to
round-off, not bit for bit, since LLVM's fast math orders the vector arithmetic differently
(tests/test_lane_step.py). simulator.Simulator chooses it (`uses_lanes`).

A group's 8 systems run in one loop: when one goes unstable, the group stops at that step (the
Simulator then raises for the first unstable system, as for the scalar kernel).
"""

import numpy as np

from ..runtime.backend import ti
from . import kernels, stages, workspace
from .layout import iterations_per_system
from ..model.rotations import (FINITE_LIMIT, LOG_SERIES_MAX_SIN2, LOG_SERIES_MIN_TRACE, ROTATION_SERIES_MAX_THETA2,
                               SPIN_LIMIT_RAD2, TINY)
from ..model.system import Model
from ..model.layouts import (CONSTRAINT, CONSTRAINT_INDEX, ELEMENT, FORCE, FORCE_INDEX, JOINT, JOINT_INDEX, SPHERE,
                             SPHERE_INDEX, STATUS, SYSTEM, VORONOI)

LANES = 8  # systems per vector: two AVX2 registers of 4 doubles
lanes = ti.types.vector(LANES, ti.f64)
ndl2 = ti.types.ndarray(dtype=lanes, ndim=2)
ndl3 = ti.types.ndarray(dtype=lanes, ndim=3)
ndl4 = ti.types.ndarray(dtype=lanes, ndim=4)
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


@ti.func
def lane_rotation(p0, p1, p2):
    """The rows of exp(-[phi]x) for 8 lanes of phi (kernels.rotation): the Taylor series in
    every lane, Rodrigues' sin and cos only in lanes beyond it (rare: a fix-up loop)."""
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    s, c2 = kernels.rotation_series(th2)
    if th2.max() > ROTATION_SERIES_MAX_THETA2:
        for k in ti.static(range(LANES)):
            if th2[k] > ROTATION_SERIES_MAX_THETA2:
                th = ti.sqrt(th2[k])
                s[k] = ti.sin(th) / th
                c2[k] = (1.0 - ti.cos(th)) / th2[k]
    a = 1.0 - c2 * th2
    return (a + c2 * (p0 * p0), s * p2 + c2 * (p0 * p1), -s * p1 + c2 * (p0 * p2),
            -s * p2 + c2 * (p1 * p0), a + c2 * (p1 * p1), s * p0 + c2 * (p1 * p2),
            s * p1 + c2 * (p2 * p0), -s * p0 + c2 * (p2 * p1), a + c2 * (p2 * p2))


@ti.func
def lane_log(m):
    """The rotation vector of the rotation m (its 9 entries row-major, 8 lanes each), as
    kernels.rotation_vector after its product: the series of theta / sin(theta) in every lane, acos
    only in lanes beyond it (a fix-up loop)."""
    v0 = m[7] - m[5]
    v1 = m[2] - m[6]
    v2 = m[3] - m[1]
    s2 = 0.25 * (v0 * v0 + v1 * v1 + v2 * v2)
    ratio = kernels.theta_over_sin_series(s2)
    tr = m[0] + m[4] + m[8]
    far = ti.cast((s2 > LOG_SERIES_MAX_SIN2) | (tr < LOG_SERIES_MIN_TRACE), ti.f64)  # (a max over a comparison's lanes does not compile)
    if far.max() > 0:
        for k in ti.static(range(LANES)):
            if far[k] > 0:
                t = ti.min(ti.max(tr[k], -1.0), 3.0)
                th = ti.acos(0.5 * t - 0.5)
                ratio[k] = th / ti.max(ti.sin(th), TINY)
    h = -0.5 * ratio
    return h * v0, h * v1, h * v2


@ti.func
def times_transpose(a, b):
    """The 9 entries (row-major) of A B^T for A, B given as 9 row-major lanes."""
    return [a[3 * (k // 3)] * b[3 * (k % 3)] + a[3 * (k // 3) + 1] * b[3 * (k % 3) + 1]
            + a[3 * (k // 3) + 2] * b[3 * (k % 3) + 2] for k in ti.static(range(9))]


@ti.func
def lane_rotation_vector(q: ti.template(), g, en, ep_):
    """The rotation vector of Qn Qp^T for 8 lanes (kernels.rotation_vector)."""
    return lane_log(times_transpose(load9(q, g, en), load9(q, g, ep_)))


@ti.func
def waveforms_at(g, t, wav: ti.template(), tab: ti.template(), wv: ti.template()):
    """Every waveform of the group's systems at time t (kernels.waveform, system by system) into
    wv (padded batch, W, 2): value, rate. One call site, so that the kernel holds one copy of it."""
    for k, w in ti.ndrange(LANES, wav.shape[1]):
        b = g * LANES + k
        r = kernels.waveform(wav, tab, b, w, t)
        wv[b, w, 0] = r[0]
        wv[b, w, 1] = r[1]


@ti.func
def wave(wv: ti.template(), g, w, which: ti.template()):
    """Waveform w of the group's 8 systems from waveforms_at: its value (which = 0) or its rate
    (which = 1); 0 for w < 0."""
    out = lanes(0.0)
    if w >= 0:
        for k in ti.static(range(LANES)):
            out[k] = wv[g * LANES + k, w, which]
    return out


@ti.func
def load9(q: ti.template(), g, e):
    """The 9 director entries of element e (row-major), as values read now."""
    return (q[g, e, 0], q[g, e, 1], q[g, e, 2], q[g, e, 3], q[g, e, 4], q[g, e, 5], q[g, e, 6], q[g, e, 7], q[g, e, 8])



@ti.func
def kinematic_update(g, nn, ne, a, x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template()):
    """x += a v; Q = exp(-a [omega]x) Q (kernels.kinematic_update) over nn nodes and ne elements.
    Returns, per lane, a sum of positions and velocities and the largest squared turn of an
    element, for the instability check."""
    check = lanes(0.0)
    for i in range(nn):
        for c in ti.static(range(3)):
            x[g, i, c] = x[g, i, c] + a * v[g, i, c]
            check = check + x[g, i, c] + v[g, i, c]
    spin = lanes(0.0)
    for e in range(ne):
        p = [a * w[g, e, c] for c in ti.static(range(3))]
        spin = ti.max(spin, p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        r = lane_rotation(p[0], p[1], p[2])
        qq = load9(q, g, e)
        for rr, cc in ti.static(ti.ndrange(3, 3)):
            q[g, e, 3 * rr + cc] = r[3 * rr] * qq[cc] + r[3 * rr + 1] * qq[3 + cc] + r[3 * rr + 2] * qq[6 + cc]
    return check, spin


@ti.func
def prescribed_values(g, n_con, con_i: ti.template(), con_f: ti.template(), wv: ti.template(), x: ti.template(),
                      q: ti.template()):
    """Held and driven ends at the time of wv: node at x0 + direction w(t), element directors at Q0."""
    for c in range(n_con):
        node = con_i[c, CONSTRAINT_INDEX.node]
        elem = con_i[c, CONSTRAINT_INDEX.element]
        if node >= 0:
            val = wave(wv, g, con_i[c, CONSTRAINT_INDEX.waveform], 0)
            for cc in ti.static(range(3)):
                x[g, node, cc] = con_f[g, c, CONSTRAINT.x0 + cc] + val * con_f[g, c, CONSTRAINT.direction + cc]
        if elem >= 0:
            for k in ti.static(range(9)):
                q[g, elem, k] = con_f[g, c, CONSTRAINT.q0 + k]


@ti.func
def prescribed_rates(g, n_con, con_i: ti.template(), con_f: ti.template(), wv: ti.template(), v: ti.template(),
                     w: ti.template()):
    """Held and driven ends at the time of wv: node velocity direction w'(t), held element not spinning."""
    for c in range(n_con):
        node = con_i[c, CONSTRAINT_INDEX.node]
        elem = con_i[c, CONSTRAINT_INDEX.element]
        if node >= 0:
            rate = wave(wv, g, con_i[c, CONSTRAINT_INDEX.waveform], 1)
            for cc in ti.static(range(3)):
                v[g, node, cc] = rate * con_f[g, c, CONSTRAINT.direction + cc]
        if elem >= 0:
            for cc in ti.static(range(3)):
                w[g, elem, cc] = lanes(0.0)


@ti.func
def strains_and_internal_forces(g, nn, ne, gam, drag: ti.template(), elem_rod: ti.template(), mass: ti.template(),
                                ep: ti.template(), x: ti.template(), v: ti.template(), q: ti.template(),
                                w: ti.template(), force: ti.template(), torque: ti.template(),
                                length: ti.template(), dil: ti.template()):
    """Damping -gamma m v, then per element the internal force of S1, the slender body drag of S8
    (if drag) and the element couples of S2 (kernels.strains_and_internal_forces); element
    lengths and dilatations for the Voronoi stage."""
    for i in range(nn):
        for c in ti.static(range(3)):
            force[g, i, c] = -gam * mass[g, i] * v[g, i, c]
    for e in range(ne):
        na = e + elem_rod[e]
        d = [x[g, na + 1, c] - x[g, na, c] for c in ti.static(range(3))]
        l = ti.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) + TINY
        inv_l = 1.0 / l
        l0 = ep[g, e, ELEMENT.l0]
        inv_l0 = ep[g, e, ELEMENT.inv_l0]
        tan = [d[c] * inv_l for c in ti.static(range(3))]
        inv_e = l0 * inv_l
        qe = load9(q, g, e)
        dl = [d[c] * inv_l0 for c in ti.static(range(3))]
        sig = [qe[3 * r] * dl[0] + qe[3 * r + 1] * dl[1] + qe[3 * r + 2] * dl[2] - ti.static(1.0 if r == 2 else 0.0)
               for r in ti.static(range(3))]
        st = [ep[g, e, ELEMENT.s + c] * sig[c] for c in ti.static(range(3))]
        lab = [(qe[c] * st[0] + qe[3 + c] * st[1] + qe[6 + c] * st[2]) * inv_e for c in ti.static(range(3))]
        if ti.static(drag):
            zeta = ep[g, e, ELEMENT.zeta]
            ve = stages.drag_velocity(ep[g, e, ELEMENT.drag_w], stages.get3(v, g, na, LANES),
                                      stages.get3(v, g, na + 1, LANES))
            vt = ve[0] * tan[0] + ve[1] * tan[1] + ve[2] * tan[2]
            half = [-0.5 * zeta * l * (ve[c] - 0.5 * vt * tan[c]) for c in ti.static(range(3))]
            for c in ti.static(range(3)):
                force[g, na, c] = force[g, na, c] + (lab[c] + half[c])
                force[g, na + 1, c] = force[g, na + 1, c] + (-lab[c] + half[c])
        else:
            for c in ti.static(range(3)):
                force[g, na, c] = force[g, na, c] + lab[c]
                force[g, na + 1, c] = force[g, na + 1, c] + (-lab[c])
        om = [w[g, e, c] for c in ti.static(range(3))]
        jw = [ep[g, e, ELEMENT.j + c] * om[c] for c in ti.static(range(3))]
        dv = [v[g, na + 1, c] - v[g, na, c] for c in ti.static(range(3))]
        de_dt = (d[0] * dv[0] + d[1] * dv[1] + d[2] * dv[2]) * inv_l * inv_l0
        qt = [qe[3 * r] * tan[0] + qe[3 * r + 1] * tan[1] + qe[3 * r + 2] * tan[2] for r in ti.static(range(3))]
        jwe = [jw[c] * inv_e for c in ti.static(range(3))]
        dil_term = de_dt * inv_e * inv_e
        for c in ti.static(range(3)):
            c1, c2 = ti.static((c + 1) % 3, (c + 2) % 3)
            torque[g, e, c] = ((qt[c1] * st[c2] - qt[c2] * st[c1]) * l0 + (jwe[c1] * om[c2] - jwe[c2] * om[c1])
                               + jw[c] * dil_term - gam * jw[c])
        length[g, e] = l
        dil[g, e] = l * inv_l0


@ti.func
def bending_and_twisting_couples(g, nv, vor_left: ti.template(), vp: ti.template(), q: ti.template(),
                                 torque: ti.template(), length: ti.template()):
    """The bending and twisting couples of S2 at each of nv Voronoi regions (kernels.bending_and_twisting_couples)."""
    for k in range(nv):
        el = vor_left[k]
        d0 = vp[g, k, VORONOI.d0]
        kv = lane_rotation_vector(q, g, el + 1, el)
        kap = [kv[c] * vp[g, k, VORONOI.inv_d0] for c in ti.static(range(3))]
        cp = [vp[g, k, VORONOI.b + c] * (kap[c] - vp[g, k, VORONOI.k0 + c]) for c in ti.static(range(3))]
        eps = 0.5 * (length[g, el] + length[g, el + 1]) * vp[g, k, VORONOI.inv_d0]
        inv3 = 1.0 / (eps * eps * eps)
        for c in ti.static(range(3)):
            c1, c2 = ti.static((c + 1) % 3, (c + 2) % 3)
            cc2 = cp[c] * inv3
            cc3 = 0.5 * (kap[c1] * cp[c2] - kap[c2] * cp[c1]) * d0 * inv3
            torque[g, el, c] = torque[g, el, c] + cc2 + cc3
            torque[g, el + 1, c] = torque[g, el + 1, c] + cc3 - cc2


@ti.func
def point_forces(g, n_frc, frc_i: ti.template(), frc_f: ti.template(), wv: ti.template(), force: ti.template()):
    """Point force p, direction times waveform, at its node at the time of wv."""
    for p in range(n_frc):
        node = frc_i[p, FORCE_INDEX.node]
        val = wave(wv, g, frc_i[p, FORCE_INDEX.waveform], 0)
        for c in ti.static(range(3)):
            force[g, node, c] = force[g, node, c] + val * frc_f[g, p, FORCE.direction + c]


@ti.func
def joint_forces(g, n_jnt, jnt_i: ti.template(), jnt_f: ti.template(), wv: ti.template(), x: ti.template(),
                 v: ti.template(), q: ti.template(), w: ti.template(), force: ti.template(), torque: ti.template()):
    """Spring-damper joints at the time of wv (kernels.joint_forces): node b held at node a +
    Q_a^T o(t), element b's orientation at C0 R(t) Q_a; equal and opposite forces and torques."""
    for j in range(n_jnt):
        na = jnt_i[j, JOINT_INDEX.node_a]
        ea = jnt_i[j, JOINT_INDEX.element_a]
        nb = jnt_i[j, JOINT_INDEX.node_b]
        eb = jnt_i[j, JOINT_INDEX.element_b]
        val = wave(wv, g, jnt_i[j, JOINT_INDEX.waveform], 0)
        rate = wave(wv, g, jnt_i[j, JOINT_INDEX.waveform], 1)
        o = [jnt_f[g, j, JOINT.offset + c] + val * jnt_f[g, j, JOINT.drive_offset + c] for c in ti.static(range(3))]
        qa = load9(q, g, ea)
        wa = [w[g, ea, c] for c in ti.static(range(3))]
        # omega x o + o'(t), in the frame of element a
        mo = [wa[(c + 1) % 3] * o[(c + 2) % 3] - wa[(c + 2) % 3] * o[(c + 1) % 3]
              + rate * jnt_f[g, j, JOINT.drive_offset + c] for c in ti.static(range(3))]
        f = [jnt_f[g, j, JOINT.k] * (x[g, na, c] + (qa[c] * o[0] + qa[3 + c] * o[1] + qa[6 + c] * o[2]) - x[g, nb, c])
             + jnt_f[g, j, JOINT.nu] * (v[g, na, c] + (qa[c] * mo[0] + qa[3 + c] * mo[1] + qa[6 + c] * mo[2])
                                     - v[g, nb, c]) for c in ti.static(range(3))]
        for c in ti.static(range(3)):
            force[g, nb, c] = force[g, nb, c] + f[c]
            force[g, na, c] = force[g, na, c] - f[c]
        qf = [qa[3 * r] * f[0] + qa[3 * r + 1] * f[1] + qa[3 * r + 2] * f[2] for r in ti.static(range(3))]
        for c in ti.static(range(3)):
            c1, c2 = ti.static((c + 1) % 3, (c + 2) % 3)
            torque[g, ea, c] = torque[g, ea, c] - (o[c1] * qf[c2] - o[c2] * qf[c1])
        if eb >= 0:
            turn = lane_rotation(val * jnt_f[g, j, JOINT.drive_rot], val * jnt_f[g, j, JOINT.drive_rot + 1],
                                 val * jnt_f[g, j, JOINT.drive_rot + 2])
            c0 = [jnt_f[g, j, JOINT.c0 + k] for k in ti.static(range(9))]
            # target = C0 R Q_a, and the couple kt log(Q_b target^T)
            cr = [c0[3 * (k // 3)] * turn[k % 3] + c0[3 * (k // 3) + 1] * turn[3 + k % 3]
                  + c0[3 * (k // 3) + 2] * turn[6 + k % 3] for k in ti.static(range(9))]
            target = [cr[3 * (k // 3)] * qa[k % 3] + cr[3 * (k // 3) + 1] * qa[3 + k % 3]
                      + cr[3 * (k // 3) + 2] * qa[6 + k % 3] for k in ti.static(range(9))]
            qb = load9(q, g, eb)
            lv = lane_log(times_transpose(qb, target))
            tau = [jnt_f[g, j, JOINT.kt] * lv[c] for c in ti.static(range(3))]
            u = [qb[c] * tau[0] + qb[3 + c] * tau[1] + qb[6 + c] * tau[2] for c in ti.static(range(3))]
            for r in ti.static(range(3)):
                torque[g, eb, r] = torque[g, eb, r] - tau[r]
                torque[g, ea, r] = torque[g, ea, r] + (qa[3 * r] * u[0] + qa[3 * r + 1] * u[1] + qa[3 * r + 2] * u[2])


@ti.func
def wave_value(wv: ti.template(), unused: ti.template(), g, w, t):
    """The value of waveform w of the group's systems at the time of wv (for the stages in
    stages.py, which pass the per-system kernel's (wav, tab, t) alike)."""
    return wave(wv, g, w, 0)


@ti.func
def dynamic_update(g, nn, ne, dt, inv_mass: ti.template(), ep: ti.template(), force: ti.template(),
                   torque: ti.template(), dil: ti.template(), v: ti.template(), w: ti.template()):
    """v += dt F / m; omega += dt e J^-1 tau."""
    for i in range(nn):
        f = dt * inv_mass[g, i]
        for c in ti.static(range(3)):
            v[g, i, c] = v[g, i, c] + f * force[g, i, c]
    for e in range(ne):
        for c in ti.static(range(3)):
            w[g, e, c] = w[g, e, c] + dt * dil[g, e] * torque[g, e, c] * ep[g, e, ELEMENT.inv_j + c]


@ti.func
def stokes_spheres(g, dt, n_sph, sph_i: ti.template(), sph_f: ti.template(), inv_mass: ti.template(),
                   ep: ti.template(), dil: ti.template(), v: ti.template(), w: ti.template()):
    """Eq. S9 by backward Euler, as kernels.stokes_spheres."""
    for k in range(n_sph):
        node = sph_i[k, SPHERE_INDEX.node]
        el = sph_i[k, SPHERE_INDEX.element]
        if node >= 0:
            den = 1.0 + dt * sph_f[g, k, SPHERE.translational] * inv_mass[g, node]
            for c in ti.static(range(3)):
                v[g, node, c] = v[g, node, c] / den
        if el >= 0:
            for c in ti.static(range(3)):
                w[g, el, c] = w[g, el, c] / (1.0 + dt * dil[g, el] * sph_f[g, k, SPHERE.rotational] * ep[g, el, ELEMENT.inv_j + c])


@ti.func
def record(g, nn, ne, r, rec_q, x: ti.template(), v: ti.template(), q: ti.template(), rec_x: ti.template(),
           rec_v: ti.template(), rec_qq: ti.template()):
    """Record r of positions and velocities, and directors if rec_q."""
    for i in range(nn):
        for c in ti.static(range(3)):
            rec_x[g, r, i, c] = x[g, i, c]
            rec_v[g, r, i, c] = v[g, i, c]
    if rec_q != 0:
        for e in range(ne):
            for k in ti.static(range(9)):
                rec_qq[g, r, e, k] = q[g, e, k]


@ti.func
def unstable(check, spin):
    """1.0 in each lane whose state is no longer finite or whose element turned over a radian."""
    return 1.0 - ti.cast(ti.abs(check) < FINITE_LIMIT, ti.f64) * ti.cast(spin <= SPIN_LIMIT_RAD2, ti.f64)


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
            s = 0  # steps whose forces are done
            a = h  # the launch starts with a half step to t + dt/2, as after a record
            t_pos = step0 * dt + h
            after_forces = 0  # whether this update completes step s (the one the check follows)
            half_done = 0  # whether it is the first half of a step cut at a record
            while True:
                check, spin = kinematic_update(g, nn, ne, a, x, v, q, w)
                waveforms_at(g, t_pos, wav, tab, wv)
                prescribed_values(g, n_con, con_i, con_f, wv, x, q)
                if after_forces != 0:
                    bad = unstable(check, spin)
                    if bad.max() > 0.0:  # stop the group, remember which systems and when
                        for k in ti.static(range(LANES)):
                            if bad[k] > 0.0:
                                status[g * LANES + k, STATUS.stopped] = 1
                                status[g * LANES + k, STATUS.step] = s - 1
                        break
                    if s % rec_every == 0:
                        record(g, nn, ne, s // rec_every - 1, rec_q, x, v, q, rec_x, rec_v, rec_qq)
                if s == n_steps:  # a launch ends on a whole step
                    break
                if half_done != 0:  # the second half of the step cut at a record
                    a = h
                    t_pos = (step0 + s) * dt + h
                    half_done = 0
                    after_forces = 0
                    continue
                waveforms_at(g, (step0 + (s + 0.5)) * dt, wav, tab, wv)
                strains_and_internal_forces(g, nn, ne, gam, drag, elem_rod, mass, ep, x, v, q, w, force, torque, length, dil)
                bending_and_twisting_couples(g, nv, vor_left, vp, q, torque, length)
                point_forces(g, n_frc, frc_i, frc_f, wv, force)
                joint_forces(g, n_jnt, jnt_i, jnt_f, wv, x, v, q, w, force, torque)
                stages.muscle_forces(g, 0.0, n_mus, mus_i, mus_f, wv, wv, wave_value, elem_rod, ep, x, q, length, force,
                                     torque, LANES)
                stages.contact_forces(g, n_cnt, cnt_i, cnt_f, elem_rod, ep, x, v, length, force, LANES)
                dynamic_update(g, nn, ne, dt, inv_mass, ep, force, torque, dil, v, w)
                stokes_spheres(g, dt, n_sph, sph_i, sph_f, inv_mass, ep, dil, v, w)
                prescribed_rates(g, n_con, con_i, con_f, wv, v, w)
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
