"""The SIMD route of the throughput work, measured on a whole step: systems as the lanes of
8-wide float64 vectors.

`advance_lanes` is the production step (taichi_rods/kernels.py: position Verlet of Eqs. S1-S2,
damping, slender body drag S8, held ends, point forces) for batches whose systems are clamped or
driven tails, written with 8 systems as the lanes of one `ti.types.vector(8, f64)`: every
per-element scalar of 8 systems is one vector, every quantity laid out [group][element][component].
Taichi scalarises the lanes and LLVM's SLP pass packs them into AVX registers. The branches of the
scalar kernel (the series/libm switch of the rotations, the drag) are selects or a rare per-lane
fix-up, and the waveforms (a few per step) are evaluated lane by lane with the production
`kernels.waveform`.

It is a measurement, not a solver path: `LaneBatch` takes a Model of such systems, runs steps and
gives back positions in the Model's layout, so that tests/test_lane_step.py can hold it to the
production kernel on the same inputs and `python -m taichi_rods_benchmarks.lane_step` can time
both on one thread.
"""

import time

import numpy as np

from taichi_rods.backend import ti
from taichi_rods import kernels
from taichi_rods.system import (EP_COUNT, EP_INV_J, EP_INV_L0, EP_J, EP_L0, EP_S, EP_ZETA, VP_B, VP_COUNT, VP_D0,
                                VP_INV_D0, VP_K0, Model)

LANES = 8
lanes = ti.types.vector(LANES, ti.f64)
ndl2 = ti.types.ndarray(dtype=lanes, ndim=2)
ndl3 = ti.types.ndarray(dtype=lanes, ndim=3)
nd3 = ti.types.ndarray(dtype=ti.f64, ndim=3)
ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)


@ti.func
def lane_rotation(p0, p1, p2):
    """The rows of exp(-[phi]x) for 8 lanes of phi (kernels.rotation): the Taylor series in
    every lane, Rodrigues' sin and cos only in lanes with |phi| >= 1e-2 (rare: a fix-up loop)."""
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    s = 1.0 - th2 / 6.0 * (1.0 - th2 / 20.0)
    c2 = 0.5 - th2 / 24.0 * (1.0 - th2 / 30.0)
    if th2.max() > 1e-4:
        for k in ti.static(range(LANES)):
            if th2[k] > 1e-4:
                th = ti.sqrt(th2[k])
                s[k] = ti.sin(th) / th
                c2[k] = (1.0 - ti.cos(th)) / th2[k]
    a = 1.0 - c2 * th2
    return (a + c2 * (p0 * p0), s * p2 + c2 * (p0 * p1), -s * p1 + c2 * (p0 * p2),
            -s * p2 + c2 * (p1 * p0), a + c2 * (p1 * p1), s * p0 + c2 * (p1 * p2),
            s * p1 + c2 * (p2 * p0), -s * p0 + c2 * (p2 * p1), a + c2 * (p2 * p2))


@ti.func
def lane_rotation_vector(q: ti.template(), g, en, ep_):
    """The rotation vector of Qn Qp^T for 8 lanes (kernels.rotation_vector): the series of
    theta / sin(theta) in every lane, acos only in lanes beyond it (a fix-up loop)."""
    m = [[q[g, en, 3 * r + 0] * q[g, ep_, 3 * c + 0] + q[g, en, 3 * r + 1] * q[g, ep_, 3 * c + 1]
          + q[g, en, 3 * r + 2] * q[g, ep_, 3 * c + 2] for c in ti.static(range(3))] for r in ti.static(range(3))]
    v0 = m[2][1] - m[1][2]
    v1 = m[0][2] - m[2][0]
    v2 = m[1][0] - m[0][1]
    s2 = 0.25 * (v0 * v0 + v1 * v1 + v2 * v2)
    ratio = 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * (5.0 / 112.0 + s2 * 35.0 / 1152.0)))
    tr = m[0][0] + m[1][1] + m[2][2]
    far = ti.cast((s2 > 2.5e-3) | (tr < 1.0), ti.f64)  # (a max over a comparison's lanes does not compile)
    if far.max() > 0:
        for k in ti.static(range(LANES)):
            if far[k] > 0:
                t = ti.min(ti.max(tr[k], -1.0), 3.0)
                th = ti.acos(0.5 * t - 0.5)
                ratio[k] = th / ti.max(ti.sin(th), 1e-300)
    h = -0.5 * ratio
    return h * v0, h * v1, h * v2


@ti.func
def lane_waveform(wav: ti.template(), tab: ti.template(), g, w, t, which: ti.template()):
    """Waveform w of the 8 systems of group g at time t, lane by lane (kernels.waveform): its
    value (which = 0) or its rate (which = 1)."""
    out = lanes(0.0)
    for k in ti.static(range(LANES)):
        out[k] = kernels.waveform(wav, tab, g * LANES + k, w, t)[which]
    return out


@ti.func
def load9(q: ti.template(), g, e):
    """The 9 director entries of element e (row-major), as values read now."""
    return (q[g, e, 0], q[g, e, 1], q[g, e, 2], q[g, e, 3], q[g, e, 4], q[g, e, 5], q[g, e, 6], q[g, e, 7], q[g, e, 8])


@ti.kernel
def advance_lanes(n_steps: ti.i32, step0: ti.f64, dt: ti.f64, drag: ti.template(),
                  elem_rod: ni1, vor_left: ni1, mass: ndl2, inv_mass: ndl2, ep: ndl3, vp: ndl3, gamma: ndl2,
                  x: ndl3, v: ndl3, q: ndl3, w: ndl3,
                  n_con: ti.i32, con_i: ni2, con_f: ndl3, n_frc: ti.i32, frc_i: ni2, frc_f: ndl3,
                  wav: nd3, tab: nd3, force: ndl3, torque: ndl3, length: ndl2, dil: ndl2):
    """n_steps steps of every group of 8 systems from step step0 (kernels.advance's order: a
    half kinematic step, then per step forces at t + dt/2, the dynamic update, and a full
    kinematic step, the last one halved), ending on a whole step."""
    n_g, n_n = x.shape[0], x.shape[1]
    n_e = q.shape[1]
    n_v = vp.shape[1]
    h = 0.5 * dt
    for g, lane in ti.ndrange(n_g, ti.static(kernels.lanes_per_system())):
        if lane == 0:
            gam = gamma[g, 0]
            for s in range(n_steps + 1):
                a = dt
                if s == 0 or s == n_steps:
                    a = h
                # kinematic (half) step and the held ends at its time
                for i in range(n_n):
                    for c in ti.static(range(3)):
                        x[g, i, c] = x[g, i, c] + a * v[g, i, c]
                for e in range(n_e):
                    r = lane_rotation(a * w[g, e, 0], a * w[g, e, 1], a * w[g, e, 2])
                    qq = load9(q, g, e)
                    for rr, cc in ti.static(ti.ndrange(3, 3)):
                        q[g, e, 3 * rr + cc] = r[3 * rr] * qq[cc] + r[3 * rr + 1] * qq[3 + cc] + r[3 * rr + 2] * qq[6 + cc]
                t_pos = (step0 + s) * dt + h
                if s == n_steps:
                    t_pos = (step0 + s) * dt
                for c in range(n_con):
                    node = con_i[c, 0]
                    elem = con_i[c, 1]
                    if node >= 0:
                        val = lane_waveform(wav, tab, g, con_i[c, 2], t_pos, 0)
                        for cc in ti.static(range(3)):
                            x[g, node, cc] = con_f[g, c, cc] + val * con_f[g, c, 3 + cc]
                    if elem >= 0:
                        for k in ti.static(range(9)):
                            q[g, elem, k] = con_f[g, c, 6 + k]
                if s < n_steps:
                    t_half = (step0 + (s + 0.5)) * dt
                    # damping, S1 (with S8) and the element couples of S2
                    for i in range(n_n):
                        for c in ti.static(range(3)):
                            force[g, i, c] = -gam * mass[g, i] * v[g, i, c]
                    for e in range(n_e):
                        na = e + elem_rod[e]
                        d = [x[g, na + 1, c] - x[g, na, c] for c in ti.static(range(3))]
                        l = ti.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) + 1e-300
                        inv_l = 1.0 / l
                        l0 = ep[g, e, EP_L0]
                        inv_l0 = ep[g, e, EP_INV_L0]
                        tan = [d[c] * inv_l for c in ti.static(range(3))]
                        inv_e = l0 * inv_l
                        qe = load9(q, g, e)
                        dl = [d[c] * inv_l0 for c in ti.static(range(3))]
                        sig = [qe[3 * r] * dl[0] + qe[3 * r + 1] * dl[1] + qe[3 * r + 2] * dl[2] - ti.static(1.0 if r == 2 else 0.0)
                               for r in ti.static(range(3))]
                        st = [ep[g, e, EP_S + c] * sig[c] for c in ti.static(range(3))]
                        lab = [(qe[c] * st[0] + qe[3 + c] * st[1] + qe[6 + c] * st[2]) * inv_e for c in ti.static(range(3))]
                        if ti.static(drag):
                            zeta = ep[g, e, EP_ZETA]
                            ve = [0.5 * (v[g, na, c] + v[g, na + 1, c]) for c in ti.static(range(3))]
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
                        jw = [ep[g, e, EP_J + c] * om[c] for c in ti.static(range(3))]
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
                    # the bending and twisting couples of S2
                    for k in range(n_v):
                        el = vor_left[k]
                        d0 = vp[g, k, VP_D0]
                        kv = lane_rotation_vector(q, g, el + 1, el)
                        kap = [kv[c] * vp[g, k, VP_INV_D0] for c in ti.static(range(3))]
                        cp = [vp[g, k, VP_B + c] * (kap[c] - vp[g, k, VP_K0 + c]) for c in ti.static(range(3))]
                        eps = 0.5 * (length[g, el] + length[g, el + 1]) * vp[g, k, VP_INV_D0]
                        inv3 = 1.0 / (eps * eps * eps)
                        for c in ti.static(range(3)):
                            c1, c2 = ti.static((c + 1) % 3, (c + 2) % 3)
                            cc2 = cp[c] * inv3
                            cc3 = 0.5 * (kap[c1] * cp[c2] - kap[c2] * cp[c1]) * d0 * inv3
                            torque[g, el, c] = torque[g, el, c] + cc2 + cc3
                            torque[g, el + 1, c] = torque[g, el + 1, c] + cc3 - cc2
                    # point forces
                    for p in range(n_frc):
                        node = frc_i[p, 0]
                        val = lane_waveform(wav, tab, g, frc_i[p, 1], t_half, 0)
                        for c in ti.static(range(3)):
                            force[g, node, c] = force[g, node, c] + val * frc_f[g, p, c]
                    # dynamic update, then the held ends' rates
                    for i in range(n_n):
                        f = dt * inv_mass[g, i]
                        for c in ti.static(range(3)):
                            v[g, i, c] = v[g, i, c] + f * force[g, i, c]
                    for e in range(n_e):
                        for c in ti.static(range(3)):
                            w[g, e, c] = w[g, e, c] + dt * dil[g, e] * torque[g, e, c] * ep[g, e, EP_INV_J + c]
                    for c in range(n_con):
                        node = con_i[c, 0]
                        elem = con_i[c, 1]
                        if node >= 0:
                            rate = lane_waveform(wav, tab, g, con_i[c, 2], t_half, 1)
                            for cc in ti.static(range(3)):
                                v[g, node, cc] = rate * con_f[g, c, 3 + cc]
                        if elem >= 0:
                            for cc in ti.static(range(3)):
                                w[g, elem, cc] = lanes(0.0)


def to_lanes(a: np.ndarray) -> np.ndarray:
    """(B, ...) float64, B a multiple of LANES -> (B / LANES, ..., LANES): lane k of group g is system g LANES + k."""
    b = a.shape[0]
    return np.ascontiguousarray(np.moveaxis(a.reshape(b // LANES, LANES, *a.shape[1:]), 1, -1))


def from_lanes(a: np.ndarray) -> np.ndarray:
    """The inverse of to_lanes."""
    return np.moveaxis(a, -1, 1).reshape(a.shape[0] * LANES, *a.shape[1:-1])


class LaneBatch:
    """A Model of held or driven tails (held ends, point forces, damping, S8; no spheres, joints,
    muscles or contacts), padded to whole groups of LANES systems, stepped by advance_lanes."""

    def __init__(self, model: Model, dt_s: float):
        if model.n_spheres or model.n_joints or model.n_muscles or model.n_contacts:
            raise ValueError("model: the lane step has no Stokes spheres, joints, muscles or contacts")
        self.model, self.dt, self.steps = model, float(dt_s), 0
        b = model.batch
        pad = (-b) % LANES
        take = np.r_[np.arange(b), np.full(pad, b - 1)].astype(int)
        rows = lambda a: to_lanes(np.asarray(a, dtype=np.float64)[take])
        st = model.state()
        self.x = rows(st.x)
        self.v = rows(st.v)
        self.q = rows(st.q.reshape(b, -1, 9))
        self.w = rows(st.w)
        self.mass, self.inv_mass = rows(model.node_mass), rows(1.0 / model.node_mass)
        self.ep, self.vp = rows(model.element_params), rows(model.voronoi_params)
        self.gamma = rows(model.system_params[:, :1])
        self.con_i = np.ascontiguousarray(model.constraint_index, dtype=np.int32).reshape(-1, 3)
        self.con_f = rows(np.asarray(model.constraint_params).reshape(b, -1, 15))
        self.frc_i = np.ascontiguousarray(model.force_index, dtype=np.int32).reshape(-1, 2)
        self.frc_f = rows(np.asarray(model.force_params).reshape(b, -1, 3))
        self.wav = np.ascontiguousarray(np.asarray(model.waveform_params)[take])
        self.tab = np.ascontiguousarray(np.asarray(model.waveform_tables)[take])
        g, n, e = self.x.shape[0], model.n_nodes, model.n_elements
        self.force, self.torque = np.zeros((g, n, 3, LANES)), np.zeros((g, e, 3, LANES))
        self.length, self.dil = np.zeros((g, e, LANES)), np.zeros((g, e, LANES))
        self.drag = bool(np.any(model.element_params[:, :, EP_ZETA] > 0.0))
        self.vor_left = np.ascontiguousarray(model.vor_left, dtype=np.int32)
        self.elem_rod = np.ascontiguousarray(model.elem_rod, dtype=np.int32)
        assert self.ep.shape[2] == EP_COUNT and self.vp.shape[2] == VP_COUNT

    def run(self, n_steps: int) -> None:
        """Advance every system n_steps steps (one launch)."""
        advance_lanes(n_steps, float(self.steps), self.dt, self.drag, self.elem_rod, self.vor_left, self.mass,
                      self.inv_mass, self.ep, self.vp, self.gamma, self.x, self.v, self.q, self.w,
                      self.con_i.shape[0], self.con_i, self.con_f, self.frc_i.shape[0], self.frc_i, self.frc_f,
                      self.wav, self.tab, self.force, self.torque, self.length, self.dil)
        self.steps += n_steps

    def positions_m(self) -> np.ndarray:
        """(B, N, 3) positions of the Model's systems."""
        return from_lanes(self.x)[: self.model.batch]

    def velocities_m_per_s(self) -> np.ndarray:
        return from_lanes(self.v)[: self.model.batch]


def main() -> None:
    """Time the lane step against the production kernel on one thread: a batch of 16 (or more,
    argv[1]) of the bench's clamped 50-element tails, ns per element-step of one system."""
    import sys

    from taichi_rods import runtime
    from taichi_rods.simulator import Simulator
    from taichi_rods_benchmarks import workloads as W

    batch = int(sys.argv[1]) if len(sys.argv) > 1 else 16
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 20000
    runtime.init("cpu", 1)
    model = Model.stack([W.tail_system(50)] * batch)
    dt = W.workload_dt_s(50)
    lane = LaneBatch(model, dt)
    sim = Simulator(model, dt)
    lane.run(100)
    sim.run(n_steps=100, record_every=100)
    rates = {}
    for name, step in (("lanes", lambda: lane.run(steps)), ("production", lambda: sim.run(n_steps=steps, record_every=steps))):
        t0 = time.perf_counter()
        step()
        rates[name] = (time.perf_counter() - t0) / (steps * batch * model.n_elements) * 1e9
    diff = np.max(np.abs(lane.positions_m() - sim.state.x)) / W.LENGTH_M
    print(f"batch {batch}, {steps + 100} steps: lanes {rates['lanes']:.2f} ns, production {rates['production']:.2f} ns "
          f"per element-step ({rates['production'] / rates['lanes']:.2f}x); positions apart by {diff:.2e} of L")


if __name__ == "__main__":
    main()
