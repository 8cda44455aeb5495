"""The stages of the step, each written once for both kernels, generic over the width of their
scalars.

`width` (a compile-time integer) is 1 in the per-system kernel (kernels.py), whose values are
float64 scalars and whose node and element 3-vectors are entries of `ti.Vector.field(3)` fields
indexed [system, i] (directors: `ti.Matrix.field(3, 3)`), and 4 or 8 in the lane kernel
(lanes.py), whose values are vectors of that many lanes and whose 3-vectors (directors) are
three (nine) such vectors indexed [group, i, component]. A stage reads and writes 3-vectors through `get3`,
`set3` and `add3` (directors through `get9` and `set9`) and works on them component by
component, so the same arithmetic runs in both. A branch on a value becomes a select, and a
branch that skips work becomes `any_of`: a plain test at width 1, and "in any lane" at a wider
width, after which the lanes that did not need the work add nothing; a closed form beyond a
series (the rotations) is a per-lane fix-up there. Parameter rows (`ep[b, e, ELEMENT.radius]`)
and element scalars (`length[b, e]`) are indexed alike in both kernels.

A stage works on the nodes, elements and Voronoi regions of a `Part` (the whole system, or one
thread's slice of a split one in the per-system kernel); `split` (compile time) says whether
the part may be less than the whole system. Waveforms reach a stage through `drive(wav, tab, b,
w, t)`, the kernel's (value, rate) of waveform w of system (group) b at time t.

In the order of a step (kernels.py gives the sequence):
kinematic_update, prescribed_values; damping_forces, strains_and_internal_forces (S1, S8, S2),
bending_and_twisting_couples (S2), point_forces, joint_forces, muscle_forces (S5-S6),
contact_forces (S7); dynamic_update, stokes_spheres (S9), prescribed_rates; record.
"""
from ..runtime.backend import ti
from ..model import rotations
from ..model.layouts import (CONSTRAINT, CONSTRAINT_INDEX, CONTACT, CONTACT_INDEX, ELEMENT, FORCE, FORCE_INDEX,
                             JOINT, JOINT_INDEX, MUSCLE, MUSCLE_INDEX, SPHERE, SPHERE_INDEX, VORONOI)
from ..model.rotations import (FINITE_LIMIT, LOG_SERIES_MAX_SIN2, LOG_SERIES_MIN_TRACE, ROTATION_SERIES_MAX_THETA2,
                               SPIN_LIMIT_RAD2, TINY)

# -- the features a kernel compiles in --------------------------------------------------------
# One bit each, in the order of the kernels' feature arguments. A step kernel is compiled for the
# set its model has (`present`), and holds no code of the stages the model lacks: an empty loop's
# code still changes how LLVM unrolls and schedules the rest of the step.
CONSTRAINTS, FORCES, SPHERES, JOINTS, MUSCLES, CONTACTS = (1 << k for k in range(6))


def present(*counts: int) -> int:
    """The compile-time feature set of a model, from its counts of prescribed ends, point forces,
    Stokes spheres, joints, muscles and contacts, in that order: the bits of those it has."""
    return sum(1 << k for k, n in enumerate(counts) if n > 0)


# the rotations' series, one definition for numpy and both kernels (model/rotations.py)
rotation_series = ti.func(rotations.rotation_series)
theta_over_sin_series = ti.func(rotations.theta_over_sin_series)


# -- the parts of a system ---------------------------------------------------------------------
@ti.dataclass
class Part:
    """The slice of one system a thread advances: nodes [n_lo, n_hi), elements [e_lo, e_hi),
    Voronoi regions [k_lo, k_hi) (those touching its elements) and, from e_ext, the one element
    below e_lo whose force reaches its first node. One part per system: the whole system."""
    n_lo: ti.i32
    n_hi: ti.i32
    e_lo: ti.i32
    e_hi: ti.i32
    e_ext: ti.i32
    k_lo: ti.i32
    k_hi: ti.i32

    @ti.func
    def has_node(self, i):
        return self.n_lo <= i and i < self.n_hi

    @ti.func
    def has_element(self, e):
        return self.e_lo <= e and e < self.e_hi


@ti.func
def whole(n_nodes, n_elements, n_voronoi):
    """The Part that is the whole system."""
    return Part(0, n_nodes, 0, n_elements, 0, 0, n_voronoi)


@ti.func
def tested(switch: ti.template(), cond):
    """cond where the compile-time switch is on, else the constant True, so that the test folds
    away and the loops compile as if it were not there. The switches: `split`, for whether a part
    owns a node or element (an unsplit system owns all of its own), and `width == 1`, for work
    that adds nothing where cond fails (at width > 1 the lanes where it fails add zeros)."""
    ok = True
    if ti.static(switch):
        ok = cond
    return ok


# -- access to 3-vectors and directors ---------------------------------------------------------
@ti.func
def get3(a: ti.template(), b, i, width: ti.template()):
    """The 3-vector entry i of system (or group) b, as its three components."""
    if ti.static(width == 1):
        return [a[b, i][c] for c in ti.static(range(3))]
    else:
        return [a[b, i, c] for c in ti.static(range(3))]


@ti.func
def add3(a: ti.template(), b, i, f, width: ti.template()):
    """a[b, i] += f, f given as three components."""
    for c in ti.static(range(3)):
        if ti.static(width == 1):
            a[b, i][c] = a[b, i][c] + f[c]
        else:
            a[b, i, c] = a[b, i, c] + f[c]


@ti.func
def get9(a: ti.template(), b, i, width: ti.template()):
    """The 3x3 matrix entry i of system (or group) b, as its nine components row by row."""
    if ti.static(width == 1):
        return [a[b, i][r, c] for r in ti.static(range(3)) for c in ti.static(range(3))]
    else:
        return [a[b, i, k] for k in ti.static(range(9))]


@ti.func
def set3(a: ti.template(), b, i, f, width: ti.template()):
    """a[b, i] = f, f given as three components."""
    for c in ti.static(range(3)):
        if ti.static(width == 1):
            a[b, i][c] = f[c]
        else:
            a[b, i, c] = f[c]


@ti.func
def set9(a: ti.template(), b, i, m, width: ti.template()):
    """a[b, i] = m, the 3x3 matrix m given as nine components row by row."""
    for r, c in ti.static(ti.ndrange(3, 3)):
        if ti.static(width == 1):
            a[b, i][r, c] = m[3 * r + c]
        else:
            a[b, i, 3 * r + c] = m[3 * r + c]


@ti.func
def columns(arr: ti.template(), b, i, c0: ti.template(), n: ti.template()):
    """n consecutive parameter columns c0.. of row i of system (group) b."""
    return [arr[b, i, c0 + c] for c in ti.static(range(n))]


@ti.func
def cross3(p, r):
    return [p[1] * r[2] - p[2] * r[1], p[2] * r[0] - p[0] * r[2], p[0] * r[1] - p[1] * r[0]]


@ti.func
def times(m, p):
    """M p for M given as nine components row by row."""
    return [m[3 * r] * p[0] + m[3 * r + 1] * p[1] + m[3 * r + 2] * p[2] for r in ti.static(range(3))]


@ti.func
def transpose_times(m, p):
    """M^T p for M given as nine components row by row."""
    return [m[c] * p[0] + m[3 + c] * p[1] + m[6 + c] * p[2] for c in ti.static(range(3))]


@ti.func
def matmul(a, m):
    """A M for A, M given as nine components row by row."""
    return [a[3 * (k // 3)] * m[k % 3] + a[3 * (k // 3) + 1] * m[3 + k % 3] + a[3 * (k // 3) + 2] * m[6 + k % 3]
            for k in ti.static(range(9))]


@ti.func
def times_transpose(a, m):
    """A M^T for A, M given as nine components row by row."""
    return [a[3 * (k // 3)] * m[3 * (k % 3)] + a[3 * (k // 3) + 1] * m[3 * (k % 3) + 1]
            + a[3 * (k // 3) + 2] * m[3 * (k % 3) + 2] for k in ti.static(range(9))]


# -- rotations ---------------------------------------------------------------------------------
@ti.func
def rotation(p, width: ti.template()):
    """exp(-[p]x) (nine components row by row) by Rodrigues' formula, its coefficients by their
    series (model/rotations.py) where that is exact to round-off, and by sin and cos beyond it
    (at width > 1: in the lanes beyond it, a rare fix-up)."""
    th2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
    s, c2 = rotation_series(th2)
    if ti.static(width == 1):
        if th2 > ROTATION_SERIES_MAX_THETA2:
            th = ti.sqrt(th2)
            s = ti.sin(th) / th
            c2 = (1.0 - ti.cos(th)) / th2
    else:
        if th2.max() > ROTATION_SERIES_MAX_THETA2:
            for k in ti.static(range(width)):
                if th2[k] > ROTATION_SERIES_MAX_THETA2:
                    th = ti.sqrt(th2[k])
                    s[k] = ti.sin(th) / th
                    c2[k] = (1.0 - ti.cos(th)) / th2[k]
    a = 1.0 - c2 * th2
    return [a + c2 * (p[0] * p[0]), s * p[2] + c2 * (p[0] * p[1]), -s * p[1] + c2 * (p[0] * p[2]),
            -s * p[2] + c2 * (p[1] * p[0]), a + c2 * (p[1] * p[1]), s * p[0] + c2 * (p[1] * p[2]),
            s * p[1] + c2 * (p[2] * p[0]), -s * p[0] + c2 * (p[2] * p[1]), a + c2 * (p[2] * p[2])]


@ti.func
def rotation_log(m, width: ti.template()):
    """The rotation vector of the rotation m (nine components row by row): with m - m^T =
    2 sin(theta) [u]x, the vector -theta u (sign as in Ref. 4); theta / sin(theta) by its series
    where that is exact to round-off (model/rotations.py, whose numpy relative_rotation_vector is
    the same computation), and by acos beyond it (at width > 1: a per-lane fix-up)."""
    v = [m[7] - m[5], m[2] - m[6], m[3] - m[1]]
    s2 = 0.25 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])  # sin^2(theta)
    ratio = theta_over_sin_series(s2)
    tr = m[0] + m[4] + m[8]
    if ti.static(width == 1):
        if s2 > LOG_SERIES_MAX_SIN2 or tr < LOG_SERIES_MIN_TRACE:
            th = ti.acos(0.5 * ti.min(ti.max(tr, -1.0), 3.0) - 0.5)
            ratio = th / ti.max(ti.sin(th), TINY)
    else:
        far = ti.cast((s2 > LOG_SERIES_MAX_SIN2) | (tr < LOG_SERIES_MIN_TRACE), ti.f64)
        if far.max() > 0:  # (a max over a comparison's lanes does not compile)
            for k in ti.static(range(width)):
                if far[k] > 0:
                    th = ti.acos(0.5 * ti.min(ti.max(tr[k], -1.0), 3.0) - 0.5)
                    ratio[k] = th / ti.max(ti.sin(th), TINY)
    h = -0.5 * ratio
    return [h * v[0], h * v[1], h * v[2]]


@ti.func
def relative_rotation(q: ti.template(), b, e_next, e_prev, width: ti.template()):
    """The rotation vector of Q_next Q_prev^T for elements e_next, e_prev (the discrete curvature
    times the Voronoi length)."""
    return rotation_log(times_transpose(get9(q, b, e_next, width), get9(q, b, e_prev, width)), width)


@ti.func
def drag_velocity(w_a, va, vb):
    """The element velocity of S8 from its nodes' velocities: w_a v_a + (1 - w_a) v_b, written as
    the mean plus (w_a - 1/2)(v_a - v_b) so that w_a = 1/2 (ELEMENT.drag_w's default) gives the
    mean's own bits; PyElastica weighs the nodes by their masses."""
    shift = w_a - 0.5
    return [0.5 * (va[c] + vb[c]) + shift * (va[c] - vb[c]) for c in ti.static(range(3))]


@ti.func
def dot3(p, r):
    return p[0] * r[0] + p[1] * r[1] + p[2] * r[2]


@ti.func
def any_of(cond, width: ti.template()):
    """Whether cond holds: at width 1 the test itself, at width > 1 in any lane."""
    if ti.static(width == 1):
        return cond != 0
    else:
        return ti.cast(cond, ti.f64).max() > 0.0  # (a max over a comparison's lanes does not compile)


HOLD_MIN = 1e-12  # contact_set: a pair overlapping by less than this of r_a + r_b (the positions'
#                   round-off) is not held
PARALLEL_BLEND = 1e-4  # closest_points(smooth): sin^2 of the angle below which s blends to the midpoint


@ti.func
def closest_points(p1, q1, p2, q2, smooth: ti.template() = False):
    """Parameters (s, t) in [0, 1] of the closest points of segments p1-q1 and p2-q2 (three
    components each): the unclamped minimum of the segments' distance, clamped to the segments.
    Parallel segments (sin^2 of their angle below 1e-12) take s = 0. With smooth, s is instead
    blended towards segment 2's midpoint projected on segment 1 where they are near parallel
    (sin^2 below about PARALLEL_BLEND), so that s moves continuously with the segments."""
    d1 = [q1[c] - p1[c] for c in ti.static(range(3))]
    d2 = [q2[c] - p2[c] for c in ti.static(range(3))]
    r = [p1[c] - p2[c] for c in ti.static(range(3))]
    a = dot3(d1, d1)
    e = dot3(d2, d2)
    f = dot3(d2, r)
    c = dot3(d1, r)
    bb = dot3(d1, d2)
    denom = a * e - bb * bb
    apart = denom > 1e-12 * a * e  # not parallel
    s = ti.select(apart, ti.min(ti.max((bb * f - c * e) / ti.select(apart, denom, 1.0), 0.0), 1.0), 0.0)
    if ti.static(smooth):
        blend = PARALLEL_BLEND * a * e
        s = ti.min(ti.max((bb * f - c * e + blend * (0.5 * bb - c) / a) / (denom + blend), 0.0), 1.0)
    tt = (bb * s + f) / e
    below = tt < 0.0
    above = tt > 1.0
    s = ti.select(below, ti.min(ti.max(-c / a, 0.0), 1.0), ti.select(above, ti.min(ti.max((bb - c) / a, 0.0), 1.0), s))
    tt = ti.select(below, 0.0, ti.select(above, 1.0, tt))
    return s, tt


@ti.func
def muscle_forces(b, t, n_mus, mus_i: ti.template(), mus_f: ti.template(), wav: ti.template(), tab: ti.template(),
                  drive: ti.template(), elem_rod: ti.template(), ep: ti.template(), x: ti.template(),
                  q: ti.template(), length: ti.template(), force: ti.template(), torque: ti.template(),
                  width: ti.template()):
    """Eqs. S5-S6: the tension F_m = share F_out(t) + c E_m A0 eps / (1 - eps) along every element
    of a muscle rod, eps = 1 - L / L0 (this step's element lengths), c = MUSCLE.cancel (1, or 0
    for a muscle that keeps its elasticity). Then, for a muscle anchored beside another rod (System.anchor_muscle), the springs
    k (x_end - anchor) on its end nodes and their in-plane moment on that rod's two elements."""
    for m in range(n_mus):
        e0 = mus_i[m, MUSCLE_INDEX.first_element]
        n = mus_i[m, MUSCLE_INDEX.elements]
        total = length[b, e0] * 0.0
        for e in range(e0, e0 + n):
            total = total + length[b, e]
        eps = 1.0 - total / mus_f[b, m, MUSCLE.rest_length]
        f_out, _ = drive(wav, tab, b, mus_i[m, MUSCLE_INDEX.waveform], t)
        tension = (mus_f[b, m, MUSCLE.share] * f_out
                   + mus_f[b, m, MUSCLE.cancel] * ep[b, e0, ELEMENT.ea] * eps / (1.0 - eps))
        for e in range(e0, e0 + n):
            na = e + elem_rod[e]
            per_length = tension / length[b, e]
            x0 = get3(x, b, na, width)
            x1 = get3(x, b, na + 1, width)
            pull = [per_length * (x1[c] - x0[c]) for c in ti.static(range(3))]
            add3(force, b, na, pull, width)
            add3(force, b, na + 1, [-p for p in pull], width)
        if mus_i[m, MUSCLE_INDEX.anchor_0] >= 0:
            muscle_anchors(b, m, e0 + elem_rod[e0], e0 + n + elem_rod[e0], mus_i, mus_f, elem_rod, x, q, force,
                           torque, width)


@ti.func
def muscle_anchors(b, m, node_0, node_1, mus_i: ti.template(), mus_f: ti.template(), elem_rod: ti.template(),
                   x: ti.template(), q: ti.template(), force: ti.template(), torque: ti.template(),
                   width: ti.template()):
    """System.anchor_muscle: the anchor of element e at its centre + arm (t_e x n) / |t_e x n|;
    the force -k (x_end - anchor) on the muscle's end node; the moment
    M = n . (a_0 x f_0) - n . (a_1 x f_1), f = k (x_end - anchor), as the couples +M n / 4 on the
    first element and -M n / 4 on the second (in their frames)."""
    k = mus_f[b, m, MUSCLE.anchor_k]
    arm = mus_f[b, m, MUSCLE.anchor_arm]
    nrm = [mus_f[b, m, MUSCLE.anchor_normal + c] for c in ti.static(range(3))]
    moment = k * 0.0
    for end, column, sign in ti.static(((0, MUSCLE_INDEX.anchor_0, 1.0), (1, MUSCLE_INDEX.anchor_1, -1.0))):
        e = mus_i[m, column]
        node = node_0 + end * (node_1 - node_0)
        i = e + elem_rod[e]
        xa = get3(x, b, i, width)
        xb = get3(x, b, i + 1, width)
        tan = [xb[c] - xa[c] for c in ti.static(range(3))]
        side = [tan[1] * nrm[2] - tan[2] * nrm[1], tan[2] * nrm[0] - tan[0] * nrm[2], tan[0] * nrm[1] - tan[1] * nrm[0]]
        scale = arm / ti.sqrt(dot3(side, side))
        a = [scale * side[c] for c in ti.static(range(3))]
        xm = get3(x, b, node, width)
        f = [k * (xm[c] - 0.5 * (xa[c] + xb[c]) - a[c]) for c in ti.static(range(3))]
        add3(force, b, node, [-fc for fc in f], width)
        axf = [a[1] * f[2] - a[2] * f[1], a[2] * f[0] - a[0] * f[2], a[0] * f[1] - a[1] * f[0]]
        moment = moment + sign * dot3(nrm, axf)
    for column, sign in ti.static(((MUSCLE_INDEX.anchor_0, 0.25), (MUSCLE_INDEX.anchor_1, -0.25))):
        e = mus_i[m, column]
        couple = sign * moment
        qe = get9(q, b, e, width)
        add3(torque, b, e, [couple * dot3([qe[3 * r], qe[3 * r + 1], qe[3 * r + 2]], nrm) for r in ti.static(range(3))],
             width)


@ti.func
def pair_gap(xa0, xa1, xb0, xb1, ra, rb, smooth: ti.template()):
    """The closest points (s, t) of segments a and b, the vector d between them (from b to a),
    its length and the overlap eps = r_a + r_b - |d| (Eq. S7)."""
    s, tt = closest_points(xa0, xa1, xb0, xb1, smooth)
    d = [(xa0[c] + s * (xa1[c] - xa0[c])) - (xb0[c] + tt * (xb1[c] - xb0[c])) for c in ti.static(range(3))]
    dist = ti.sqrt(dot3(d, d))
    return s, tt, d, dist, ra + rb - dist


@ti.func
def contact_set(b, n_cnt, cnt_i: ti.template(), elem_rod: ti.template(), ep: ti.template(), x: ti.template(),
                held: ti.template()):
    """held[b, p] = H(eps) of Eq. S7 (1 or 0) for every element pair p of every contact at the
    positions x of system b, the pairs numbered contact by contact, a's element major."""
    p = 0
    for cc in range(n_cnt):
        for ea in range(cnt_i[cc, CONTACT_INDEX.a_lo], cnt_i[cc, CONTACT_INDEX.a_hi]):
            ia = ea + elem_rod[ea]
            for eb in range(cnt_i[cc, CONTACT_INDEX.b_lo], cnt_i[cc, CONTACT_INDEX.b_hi]):
                ib = eb + elem_rod[eb]
                ra, rb = ep[b, ea, ELEMENT.radius], ep[b, eb, ELEMENT.radius]
                _s, _t, _d, dist, overlap = pair_gap(get3(x, b, ia, 1), get3(x, b, ia + 1, 1), get3(x, b, ib, 1),
                                                    get3(x, b, ib + 1, 1), ra, rb, False)
                held[b, p] = ti.select((overlap > HOLD_MIN * (ra + rb)) & (dist > 0.0), 1.0, 0.0)
                p += 1


@ti.func
def contact_forces(b, n_cnt, cnt_i: ti.template(), cnt_f: ti.template(), elem_rod: ti.template(), ep: ti.template(),
                   x: ti.template(), v: ti.template(), length: ti.template(), force: ti.template(),
                   width: ti.template(), hold: ti.template() = False, held: ti.template() = 0):
    """Eq. S7 between element ranges of two rods: a repulsion k eps plus damping along the normal
    where the segments overlap (eps = r_a + r_b - d > 0), applied at the closest points and split
    linearly to the segments' nodes. A pair whose bounding spheres are apart is skipped (in every
    lane, at width > 1). With hold (width 1), H(eps) is instead held[b % rows, p] (contact_set at
    the start of an implicit step): k eps - gamma v.n acts on the pairs held in contact, whatever
    eps becomes within the step, and on no others, and closest_points is smooth."""
    p = 0
    for cc in range(n_cnt):
        k = cnt_f[b, cc, CONTACT.k]
        gamma = cnt_f[b, cc, CONTACT.gamma]
        for ea in range(cnt_i[cc, CONTACT_INDEX.a_lo], cnt_i[cc, CONTACT_INDEX.a_hi]):
            ia = ea + elem_rod[ea]
            ra = ep[b, ea, ELEMENT.radius]
            for eb in range(cnt_i[cc, CONTACT_INDEX.b_lo], cnt_i[cc, CONTACT_INDEX.b_hi]):
                ib = eb + elem_rod[eb]
                rb = ep[b, eb, ELEMENT.radius]
                xa0, xa1 = get3(x, b, ia, width), get3(x, b, ia + 1, width)
                xb0, xb1 = get3(x, b, ib, width), get3(x, b, ib + 1, width)
                near = xa0[0] * 0.0 > 1.0  # (False, at the stage's width)
                if ti.static(not hold):
                    mid = [0.5 * (xa0[c] + xa1[c] - xb0[c] - xb1[c]) for c in ti.static(range(3))]
                    reach = ra + rb + 0.5 * (length[b, ea] + length[b, eb])
                    near = dot3(mid, mid) < reach * reach
                else:
                    near = held[b % held.shape[0], p] > 0.0
                p += 1
                if any_of(near, width):  # bounding spheres overlap (or held): look closer
                    s, tt, d, dist, overlap = pair_gap(xa0, xa1, xb0, xb1, ra, rb, hold)
                    hit = near & (dist > 0.0)
                    if ti.static(not hold):
                        hit = hit & (overlap > 0.0)
                    if any_of(hit, width):
                        safe = ti.select(hit, dist, 1.0)
                        n = [d[c] / safe for c in ti.static(range(3))]
                        va0, va1 = get3(v, b, ia, width), get3(v, b, ia + 1, width)
                        vb0, vb1 = get3(v, b, ib, width), get3(v, b, ib + 1, width)
                        rel = [(va0[c] + s * (va1[c] - va0[c])) - (vb0[c] + tt * (vb1[c] - vb0[c]))
                               for c in ti.static(range(3))]
                        mag = ti.select(hit, k * overlap - gamma * dot3(rel, n), 0.0)
                        f = [mag * n[c] for c in ti.static(range(3))]
                        add3(force, b, ia, [(1.0 - s) * fc for fc in f], width)
                        add3(force, b, ia + 1, [s * fc for fc in f], width)
                        add3(force, b, ib, [-(1.0 - tt) * fc for fc in f], width)
                        add3(force, b, ib + 1, [-tt * fc for fc in f], width)


@ti.func
def zeros(width: ti.template()):
    """0.0 at the stage's width."""
    if ti.static(width == 1):
        return 0.0
    else:
        return ti.Vector([0.0 for _ in ti.static(range(width))], dt=ti.f64)


# -- the kinematic update and the prescribed ends ----------------------------------------------
@ti.func
def kinematic_update(b, a, x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template(),
                     own: ti.template(), width: ti.template()):
    """Position Verlet's kinematic (sub)step over a: x += a v; Q = exp(-a [omega]x) Q on the
    part's nodes and elements. Returns, for the instability check (`unstable`), a sum of the
    positions and velocities and the largest squared turn of an element."""
    check = zeros(width)
    for i in range(own.n_lo, own.n_hi):
        xi = get3(x, b, i, width)
        vi = get3(v, b, i, width)
        xn = [xi[c] + a * vi[c] for c in ti.static(range(3))]
        set3(x, b, i, xn, width)
        check = check + (xn[0] + xn[1] + xn[2]) + (vi[0] + vi[1] + vi[2])
    spin = zeros(width)
    for e in range(own.e_lo, own.e_hi):
        wi = get3(w, b, e, width)
        p = [a * wi[c] for c in ti.static(range(3))]
        spin = ti.max(spin, p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        set9(q, b, e, matmul(rotation(p, width), get9(q, b, e, width)), width)
    return check, spin


@ti.func
def unstable(check, spin):
    """1.0 (in each lane) where the state is no longer finite or an element turned over a radian
    in one (sub)step, else 0.0."""
    return 1.0 - ti.cast(ti.abs(check) < FINITE_LIMIT, ti.f64) * ti.cast(spin <= SPIN_LIMIT_RAD2, ti.f64)


@ti.func
def prescribed_values(b, t, n_con, con_i: ti.template(), con_f: ti.template(), wav: ti.template(),
                      tab: ti.template(), drive: ti.template(), x: ti.template(), q: ti.template(),
                      own: ti.template(), width: ti.template()):
    """Prescribed ends at time t (System.hold, System.drive): node at x0 + direction w(t), held
    element's directors at Q0, on the part's nodes and elements."""
    for c in range(n_con):
        node = con_i[c, CONSTRAINT_INDEX.node]
        elem = con_i[c, CONSTRAINT_INDEX.element]
        if own.has_node(node):
            val, _ = drive(wav, tab, b, con_i[c, CONSTRAINT_INDEX.waveform], t)
            x0 = columns(con_f, b, c, CONSTRAINT.x0, 3)
            d = columns(con_f, b, c, CONSTRAINT.direction, 3)
            set3(x, b, node, [x0[k] + val * d[k] for k in ti.static(range(3))], width)
        if own.has_element(elem):
            set9(q, b, elem, columns(con_f, b, c, CONSTRAINT.q0, 9), width)


@ti.func
def prescribed_rates(b, t, n_con, con_i: ti.template(), con_f: ti.template(), wav: ti.template(),
                     tab: ti.template(), drive: ti.template(), v: ti.template(), w: ti.template(),
                     own: ti.template(), width: ti.template()):
    """Prescribed ends at time t: node velocity direction w'(t), held element not spinning, on
    the part's nodes and elements."""
    for c in range(n_con):
        node = con_i[c, CONSTRAINT_INDEX.node]
        elem = con_i[c, CONSTRAINT_INDEX.element]
        if own.has_node(node):
            _, rate = drive(wav, tab, b, con_i[c, CONSTRAINT_INDEX.waveform], t)
            d = columns(con_f, b, c, CONSTRAINT.direction, 3)
            set3(v, b, node, [rate * d[k] for k in ti.static(range(3))], width)
        if own.has_element(elem):
            z = zeros(width)
            set3(w, b, elem, [z, z, z], width)


# -- the rods' internal forces and couples -----------------------------------------------------
@ti.func
def segment_length(d):
    """|d|, kept off zero so that 1 / l stays finite for a collapsed element."""
    return ti.sqrt(dot3(d, d)) + TINY


@ti.func
def element_length(x: ti.template(), elem_rod: ti.template(), b, e, width: ti.template()):
    na = e + elem_rod[e]
    xa = get3(x, b, na, width)
    xb = get3(x, b, na + 1, width)
    return segment_length([xb[c] - xa[c] for c in ti.static(range(3))])


@ti.func
def damping_forces(b, gamma, mass: ti.template(), v: ti.template(), force: ti.template(), own: ti.template(),
                   width: ti.template()):
    """The force sum starts from the linear damping -gamma m v on the part's nodes."""
    for i in range(own.n_lo, own.n_hi):
        vi = get3(v, b, i, width)
        s = -gamma * mass[b, i]
        set3(force, b, i, [s * vi[c] for c in ti.static(range(3))], width)


@ti.func
def slender_body_drag(zeta, l, tan, ve):
    """Eq. S8 on one element, half of it for each of its two nodes: -zeta_perp l (v - (v . t) t / 2) / 2
    with v the element's velocity (drag_velocity) and t its tangent."""
    scale = -0.5 * zeta * l
    along = 0.5 * dot3(ve, tan)
    return [scale * (ve[c] - along * tan[c]) for c in ti.static(range(3))]


@ti.func
def element_couples(gamma, qt, stress, l0, inv_e, jw, omega, de_dt):
    """Eq. S2's terms of one element, given Q t, the stress n and J omega: the shear/stretch couple
    (Q t x n) l0, the Lagrangian transport (J omega / e) x omega, the unsteady dilatation
    J omega de/dt / e^2, and the linear damping -gamma J omega."""
    shear = cross3(qt, stress)
    transport = cross3([jw[c] * inv_e for c in ti.static(range(3))], omega)
    dil_term = de_dt * inv_e * inv_e
    return [shear[c] * l0 + transport[c] + jw[c] * dil_term - gamma * jw[c] for c in ti.static(range(3))]


@ti.func
def node_forces(force: ti.template(), b, na, fa, fb, own: ti.template(), split: ti.template(), width: ti.template()):
    """An element's forces fa on its first node na and fb on its second, where the part owns them."""
    if tested(split, na >= own.n_lo):
        add3(force, b, na, fa, width)
    if tested(split, na + 1 < own.n_hi):
        add3(force, b, na + 1, fb, width)


@ti.func
def strains_and_internal_forces(b, gamma, drag: ti.template(), elem_rod: ti.template(), ep: ti.template(),
                                x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template(),
                                force: ti.template(), torque: ti.template(), length: ti.template(),
                                dil: ti.template(), own: ti.template(), split: ti.template(),
                                width: ti.template()):
    """Eq. S1 per element: the strain sigma = Q (d / l0) - d3, the stress n = S sigma and the
    internal force Q^T n / e, added with opposite signs to the element's two nodes (Delta^h);
    Eq. S8 on the element (slender_body_drag; if drag, a compile-time switch); Eq. S2's couples
    of the element (element_couples); and its length and dilatation e = l / l0 for the stages after it. Elements from e_ext: the
    one below the part's range pushes on its first node."""
    for e in range(own.e_ext, own.e_hi):
        na = e + elem_rod[e]
        xa = get3(x, b, na, width)
        xb = get3(x, b, na + 1, width)
        d = [xb[c] - xa[c] for c in ti.static(range(3))]
        l = segment_length(d)
        inv_l = 1.0 / l
        l0 = ep[b, e, ELEMENT.l0]
        inv_l0 = ep[b, e, ELEMENT.inv_l0]
        tan = [d[c] * inv_l for c in ti.static(range(3))]
        inv_e = l0 * inv_l
        qe = get9(q, b, e, width)
        qd = times(qe, [d[c] * inv_l0 for c in ti.static(range(3))])
        sigma = [qd[r] - ti.static(1.0 if r == 2 else 0.0) for r in ti.static(range(3))]
        stress = [ep[b, e, ELEMENT.s + c] * sigma[c] for c in ti.static(range(3))]
        lab = [f * inv_e for f in transpose_times(qe, stress)]
        if ti.static(drag):
            zeta = ep[b, e, ELEMENT.zeta]
            if tested(width == 1, zeta > 0.0):
                ve = drag_velocity(ep[b, e, ELEMENT.drag_w], get3(v, b, na, width), get3(v, b, na + 1, width))
                half = slender_body_drag(zeta, l, tan, ve)
                node_forces(force, b, na, [lab[c] + half[c] for c in ti.static(range(3))],
                            [-lab[c] + half[c] for c in ti.static(range(3))], own, split, width)
            else:
                node_forces(force, b, na, lab, [-f for f in lab], own, split, width)
        else:
            node_forces(force, b, na, lab, [-f for f in lab], own, split, width)
        if tested(split, e >= own.e_lo):
            om = get3(w, b, e, width)
            jw = [ep[b, e, ELEMENT.j + c] * om[c] for c in ti.static(range(3))]
            va = get3(v, b, na, width)
            vb = get3(v, b, na + 1, width)
            de_dt = dot3(d, [vb[c] - va[c] for c in ti.static(range(3))]) * inv_l * inv_l0
            set3(torque, b, e, element_couples(gamma, times(qe, tan), stress, l0, inv_e, jw, om, de_dt), width)
            length[b, e] = l
            dil[b, e] = l * inv_l0


@ti.func
def bending_and_twisting_couples(b, vor_left: ti.template(), elem_rod: ti.template(), vp: ti.template(),
                                 x: ti.template(), q: ti.template(), torque: ti.template(), length: ti.template(),
                                 own: ti.template(), split: ti.template(), width: ti.template()):
    """Eq. S2 per Voronoi region: the curvature kappa = (rotation vector of Q_k+1 Q_k^T) / D0,
    the couple B (kappa - kappa0) / eps^3 added with opposite signs to the two elements
    (Delta^h), and the twist term kappa x B (kappa - kappa0) D0 / (2 eps^3) to both (A^h);
    eps = (l_k + l_k+1) / (2 D0), the lengths of this step's elements (a neighbouring part's
    element, whose length is being written now, measured again)."""
    for k in range(own.k_lo, own.k_hi):
        el = vor_left[k]
        d0 = vp[b, k, VORONOI.d0]
        inv_d0 = vp[b, k, VORONOI.inv_d0]
        kv = relative_rotation(q, b, el + 1, el, width)
        kappa = [kv[c] * inv_d0 for c in ti.static(range(3))]
        couple = [vp[b, k, VORONOI.b + c] * (kappa[c] - vp[b, k, VORONOI.k0 + c]) for c in ti.static(range(3))]
        l_left = length[b, el]
        l_right = length[b, el + 1]
        if ti.static(split):
            if el < own.e_lo:
                l_left = element_length(x, elem_rod, b, el, width)
            if el + 1 >= own.e_hi:
                l_right = element_length(x, elem_rod, b, el + 1, width)
        eps = 0.5 * (l_left + l_right) * inv_d0
        inv3 = 1.0 / (eps * eps * eps)
        kc = cross3(kappa, couple)
        c2 = [couple[c] * inv3 for c in ti.static(range(3))]
        c3 = [0.5 * kc[c] * d0 * inv3 for c in ti.static(range(3))]
        if tested(split, el >= own.e_lo):
            add3(torque, b, el, [c2[c] + c3[c] for c in ti.static(range(3))], width)
        if tested(split, el + 1 < own.e_hi):
            add3(torque, b, el + 1, [c3[c] - c2[c] for c in ti.static(range(3))], width)


# -- external forces ---------------------------------------------------------------------------
@ti.func
def point_forces(b, t, n_frc, frc_i: ti.template(), frc_f: ti.template(), wav: ti.template(), tab: ti.template(),
                 drive: ti.template(), force: ti.template(), own: ti.template(), width: ti.template()):
    """Point forces w(t) direction on the part's nodes (System.add_point_force)."""
    for k in range(n_frc):
        node = frc_i[k, FORCE_INDEX.node]
        if own.has_node(node):
            val, _ = drive(wav, tab, b, frc_i[k, FORCE_INDEX.waveform], t)
            d = columns(frc_f, b, k, FORCE.direction, 3)
            add3(force, b, node, [val * d[c] for c in ti.static(range(3))], width)


@ti.func
def joint_forces(b, t, n_jnt, jnt_i: ti.template(), jnt_f: ti.template(), wav: ti.template(), tab: ti.template(),
                 drive: ti.template(), x: ti.template(), v: ti.template(), q: ti.template(), w: ti.template(),
                 force: ti.template(), torque: ti.template(), width: ti.template()):
    """Spring-damper joints (System.add_joint): node b held at node a + Q_a^T o(t) by
    f = k gap + nu slip, element b's orientation at C0 R(t) Q_a by the couple kt log(Q_b target^T);
    equal and opposite forces and torques on the two rods."""
    for j in range(n_jnt):
        na = jnt_i[j, JOINT_INDEX.node_a]
        ea = jnt_i[j, JOINT_INDEX.element_a]
        nb = jnt_i[j, JOINT_INDEX.node_b]
        eb = jnt_i[j, JOINT_INDEX.element_b]
        val, rate = drive(wav, tab, b, jnt_i[j, JOINT_INDEX.waveform], t)
        offset = columns(jnt_f, b, j, JOINT.offset, 3)
        moving = columns(jnt_f, b, j, JOINT.drive_offset, 3)
        o = [offset[c] + val * moving[c] for c in ti.static(range(3))]
        qa = get9(q, b, ea, width)
        wo = cross3(get3(w, b, ea, width), o)
        qo = transpose_times(qa, o)
        qm = transpose_times(qa, [wo[c] + rate * moving[c] for c in ti.static(range(3))])  # omega x o + o'(t)
        xa, xb = get3(x, b, na, width), get3(x, b, nb, width)
        va, vb = get3(v, b, na, width), get3(v, b, nb, width)
        k = jnt_f[b, j, JOINT.k]
        nu = jnt_f[b, j, JOINT.nu]
        f = [k * (xa[c] + qo[c] - xb[c]) + nu * (va[c] + qm[c] - vb[c]) for c in ti.static(range(3))]
        add3(force, b, nb, f, width)
        add3(force, b, na, [-fc for fc in f], width)
        arm = cross3(o, times(qa, f))
        add3(torque, b, ea, [-m for m in arm], width)
        if eb >= 0:
            turn_axis = columns(jnt_f, b, j, JOINT.drive_rot, 3)
            turn = rotation([val * turn_axis[c] for c in ti.static(range(3))], width)
            target = matmul(matmul(columns(jnt_f, b, j, JOINT.c0, 9), turn), qa)
            qb = get9(q, b, eb, width)
            lv = rotation_log(times_transpose(qb, target), width)
            tau = [jnt_f[b, j, JOINT.kt] * lv[c] for c in ti.static(range(3))]
            add3(torque, b, eb, [-tc for tc in tau], width)
            add3(torque, b, ea, times(qa, transpose_times(qb, tau)), width)


# -- the dynamic update ------------------------------------------------------------------------
@ti.func
def dynamic_update(b, dt, inv_mass: ti.template(), ep: ti.template(), force: ti.template(), torque: ti.template(),
                   dil: ti.template(), v: ti.template(), w: ti.template(), own: ti.template(), width: ti.template()):
    """v += dt F / m on the part's nodes; omega += dt e J^-1 tau on its elements."""
    for i in range(own.n_lo, own.n_hi):
        s = dt * inv_mass[b, i]
        vi = get3(v, b, i, width)
        fi = get3(force, b, i, width)
        set3(v, b, i, [vi[c] + s * fi[c] for c in ti.static(range(3))], width)
    for e in range(own.e_lo, own.e_hi):
        tq = get3(torque, b, e, width)
        wi = get3(w, b, e, width)
        s = dt * dil[b, e]
        set3(w, b, e, [wi[c] + s * tq[c] * ep[b, e, ELEMENT.inv_j + c] for c in ti.static(range(3))], width)


@ti.func
def stokes_spheres(b, dt, n_sph, sph_i: ti.template(), sph_f: ti.template(), inv_mass: ti.template(),
                   ep: ti.template(), dil: ti.template(), v: ti.template(), w: ti.template(), own: ti.template(),
                   width: ti.template()):
    """Eq. S9, backward Euler: v = (v + dt F / m) / (1 + dt c / m) with c = 6 pi mu R, and the same
    for omega with 8 pi mu R^3. A sphere much larger than its element (a 1 mm head on a 20 um
    rod) would make the explicit drag, and above all its rotational part, limit the time step by
    orders of magnitude."""
    for k in range(n_sph):
        node = sph_i[k, SPHERE_INDEX.node]
        el = sph_i[k, SPHERE_INDEX.element]
        if own.has_node(node):
            den = 1.0 + dt * sph_f[b, k, SPHERE.translational] * inv_mass[b, node]
            vi = get3(v, b, node, width)
            set3(v, b, node, [vi[c] / den for c in ti.static(range(3))], width)
        if own.has_element(el):
            wi = get3(w, b, el, width)
            s = dt * dil[b, el] * sph_f[b, k, SPHERE.rotational]
            set3(w, b, el, [wi[c] / (1.0 + s * ep[b, el, ELEMENT.inv_j + c]) for c in ti.static(range(3))], width)


# -- records -----------------------------------------------------------------------------------
@ti.func
def record(b, r, rec_q, x: ti.template(), v: ti.template(), q: ti.template(), rec_x: ti.template(),
           rec_v: ti.template(), rec_qq: ti.template(), own: ti.template(), width: ti.template()):
    """Record r of the part's positions and velocities, and directors if rec_q (records indexed
    [system, r, i] at width 1, [group, r, i, component] at width > 1)."""
    for i in range(own.n_lo, own.n_hi):
        xi = get3(x, b, i, width)
        vi = get3(v, b, i, width)
        for c in ti.static(range(3)):
            if ti.static(width == 1):
                rec_x[b, r, i][c] = xi[c]
                rec_v[b, r, i][c] = vi[c]
            else:
                rec_x[b, r, i, c] = xi[c]
                rec_v[b, r, i, c] = vi[c]
    if rec_q != 0:
        for e in range(own.e_lo, own.e_hi):
            qe = get9(q, b, e, width)
            for k in ti.static(range(9)):
                if ti.static(width == 1):
                    rec_qq[b, r, e][k // 3, k % 3] = qe[k]
                else:
                    rec_qq[b, r, e, k] = qe[k]
