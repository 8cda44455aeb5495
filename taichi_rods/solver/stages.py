"""Stages of the step written once for both kernels, generic over the width of their scalars.

`width` (a compile-time integer) is 1 in the per-system kernel (kernels.py), whose values are
float64 scalars and whose node and element 3-vectors are entries of `ti.Vector.field(3)` fields
indexed [system, i], and lanes.LANES in the lane kernel (lanes.py), whose values are 8-lane
vectors and whose 3-vectors are three such vectors indexed [group, i, component]. A stage reads
and writes 3-vectors through `get3` and `add3` and works on them component by component, so the
same arithmetic runs in both. A branch on a value becomes a select, and a branch that skips
work becomes `any_of`: a plain test at width 1, and "in any lane" at width 8, after which the
lanes that did not need the work add nothing. Parameter rows (`ep[b, e, ELEMENT.radius]`,
`cnt_f[b, c, CONTACT.k]`) and element scalars (`length[b, e]`) are indexed alike in both kernels.

The stages here: muscles (S5-S6, with their optional side anchors), contact (S7) and the
element velocity of the slender body drag (S8). The others are still written out in each kernel.
"""
from ..runtime.backend import ti
from ..model.layouts import CONTACT, CONTACT_INDEX, ELEMENT, MUSCLE, MUSCLE_INDEX


@ti.func
def get3(a: ti.template(), b, i, width: ti.template()):
    """The 3-vector entry i of system (or group) b, as its three components."""
    if ti.static(width == 1):
        return a[b, i][0], a[b, i][1], a[b, i][2]
    else:
        return a[b, i, 0], a[b, i, 1], a[b, i, 2]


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


@ti.func
def closest_points(p1, q1, p2, q2):
    """Parameters (s, t) in [0, 1] of the closest points of segments p1-q1 and p2-q2 (three
    components each): the unclamped minimum of the segments' distance, clamped to the segments."""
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
    tt = (bb * s + f) / e
    below = tt < 0.0
    above = tt > 1.0
    s = ti.select(below, ti.min(ti.max(-c / a, 0.0), 1.0), ti.select(above, ti.min(ti.max((bb - c) / a, 0.0), 1.0), s))
    tt = ti.select(below, 0.0, ti.select(above, 1.0, tt))
    return s, tt


@ti.func
def muscle_forces(b, t, n_mus, mus_i: ti.template(), mus_f: ti.template(), wav: ti.template(), tab: ti.template(),
                  value: ti.template(), elem_rod: ti.template(), ep: ti.template(), x: ti.template(),
                  q: ti.template(), length: ti.template(), force: ti.template(), torque: ti.template(),
                  width: ti.template()):
    """Eqs. S5-S6: the tension F_m = share F_out(t) + c E_m A0 eps / (1 - eps) along every element
    of a muscle rod, eps = 1 - L / L0 (this step's element lengths), c = MUSCLE.cancel (1, or 0
    for a muscle that keeps its elasticity); `value(wav, tab, b, w, t)` is the kernel's waveform w
    at t. Then, for a muscle anchored beside another rod (System.anchor_muscle), the springs
    k (x_end - anchor) on its end nodes and their in-plane moment on that rod's two elements."""
    for m in range(n_mus):
        e0 = mus_i[m, MUSCLE_INDEX.first_element]
        n = mus_i[m, MUSCLE_INDEX.elements]
        total = length[b, e0] * 0.0
        for e in range(e0, e0 + n):
            total = total + length[b, e]
        eps = 1.0 - total / mus_f[b, m, MUSCLE.rest_length]
        tension = (mus_f[b, m, MUSCLE.share] * value(wav, tab, b, mus_i[m, MUSCLE_INDEX.waveform], t)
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
def contact_forces(b, n_cnt, cnt_i: ti.template(), cnt_f: ti.template(), elem_rod: ti.template(), ep: ti.template(),
                   x: ti.template(), v: ti.template(), length: ti.template(), force: ti.template(),
                   width: ti.template()):
    """Eq. S7 between element ranges of two rods: a repulsion k eps plus damping along the normal
    where the segments overlap (eps = r_a + r_b - d > 0), applied at the closest points and split
    linearly to the segments' nodes. A pair whose bounding spheres are apart is skipped (in every
    lane, at width > 1)."""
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
                mid = [0.5 * (xa0[c] + xa1[c] - xb0[c] - xb1[c]) for c in ti.static(range(3))]
                reach = ra + rb + 0.5 * (length[b, ea] + length[b, eb])
                near = dot3(mid, mid) < reach * reach
                if any_of(near, width):  # bounding spheres overlap: look closer
                    s, tt = closest_points(xa0, xa1, xb0, xb1)
                    d = [(xa0[c] + s * (xa1[c] - xa0[c])) - (xb0[c] + tt * (xb1[c] - xb0[c])) for c in ti.static(range(3))]
                    dist = ti.sqrt(dot3(d, d))
                    overlap = ra + rb - dist
                    hit = near & (overlap > 0.0) & (dist > 0.0)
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
