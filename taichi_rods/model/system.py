"""Build a system (rods, boundary conditions, forces, drag) and freeze it into flat arrays.

`System` collects the pieces in Python; `Model.stack([...])` freezes one or more systems of
the same shape (same rods' element counts, same lists of constraints, forces, drags) into
arrays with a leading batch axis, which the fused kernel advances together. Everything SI.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import geometry
from ..checks import finite, positive
from ..errors import InputError
from .layouts import (CONSTRAINT, CONSTRAINT_INDEX, CONTACT, CONTACT_INDEX, ELEMENT, FORCE, FORCE_INDEX, JOINT,
                      JOINT_INDEX, MUSCLE, MUSCLE_INDEX, SPHERE, SPHERE_INDEX, SYSTEM, VORONOI)
from .rod import Rod
from .state import State
from .waveforms import N_PARAMS, Waveform, Zero

# default joint stiffnesses, relative to the softer adjoining element's EA / l0 and EI / l0
JOINT_STIFFNESS_FACTOR = 1.0
JOINT_ROTATIONAL_FACTOR = 30.0


@dataclass
class _Constraint:
    rod: int
    node: int            # local node index, or None
    element: int | None  # local element whose directors are held, or None
    direction: np.ndarray
    waveform: Waveform


@dataclass
class _PointForce:
    rod: int
    node: int
    direction: np.ndarray
    waveform: Waveform


@dataclass
class _Sphere:
    rod: int
    node: int
    element: int
    translational: float
    rotational: float


@dataclass
class _Joint:
    rod_a: int
    node_a: int
    elem_a: int
    rod_b: int
    node_b: int
    elem_b: int | None       # None: no rotational spring (a pin)
    stiffness: float
    damping: float
    rotational_stiffness: float
    offset: np.ndarray       # lab frame, in the reference configuration
    drive: Waveform | None
    drive_offset: np.ndarray   # lab frame, per unit of the drive waveform
    drive_rotation: np.ndarray  # lab frame rotation vector (rad) per unit of the drive waveform


@dataclass
class _Muscle:
    rod: int
    waveform: Waveform
    scale: float
    cancel_elasticity: bool = True
    anchor: "_MuscleAnchor | None" = None


@dataclass
class _MuscleAnchor:
    rod: int                  # the rod the muscle's ends are anchored beside
    elements: tuple[int, int]  # local elements of that rod, for the first and the last node
    stiffness: float
    arm: float
    normal: np.ndarray


@dataclass
class _Contact:
    rod_a: int
    elems_a: tuple[int, int]
    rod_b: int
    elems_b: tuple[int, int]
    stiffness: float
    damping: float


@dataclass
class System:
    """One simulated system: rods plus what acts on them. Methods return self for chaining."""

    rods: list[Rod] = field(default_factory=list)
    damping_rate_1_per_s: float = 0.0
    _constraints: list[_Constraint] = field(default_factory=list)
    _forces: list[_PointForce] = field(default_factory=list)
    _spheres: list[_Sphere] = field(default_factory=list)
    _sbt: dict[int, np.ndarray] = field(default_factory=dict)  # per-element zeta_perp
    _sbt_weight: dict[int, np.ndarray | float] = field(default_factory=dict)  # per-element ELEMENT.drag_w
    _joints: list[_Joint] = field(default_factory=list)
    _muscles: list[_Muscle] = field(default_factory=list)
    _contacts: list[_Contact] = field(default_factory=list)

    # -- rods ---------------------------------------------------------------------------------
    def add_rod(self, rod: Rod) -> int:
        """Add a rod; returns its index."""
        if not isinstance(rod, Rod):
            raise InputError(f"rod: expected a taichi_rods.Rod, got {type(rod).__name__}")
        if any(r.name == rod.name for r in self.rods):
            raise InputError(f"rod.name: {rod.name!r} already used in this system")
        self.rods.append(rod)
        return len(self.rods) - 1

    def _rod(self, rod: int) -> Rod:
        if not isinstance(rod, (int, np.integer)) or not 0 <= rod < len(self.rods):
            raise InputError(f"rod: got {rod!r}; allowed range 0..{len(self.rods) - 1}")
        return self.rods[rod]

    def _node(self, rod: int, node: int) -> int:
        n = self._rod(rod).n_elements + 1
        if not isinstance(node, (int, np.integer)) or not -n <= node < n:
            raise InputError(f"node: got {node!r}; allowed range {-n}..{n - 1} for rod {self.rods[rod].name!r}")
        return int(node) % n

    # -- boundary conditions ------------------------------------------------------------------
    def clamp(self, rod: int, end: int = 0) -> "System":
        """Fix the end node (end = 0 or -1) and the directors of the adjacent element."""
        return self.prescribe_end(rod, end, Zero(), direction=(1.0, 0.0, 0.0))

    def prescribe_end(self, rod: int, end: int, waveform: Waveform, direction, hold_directors: bool = True) -> "System":
        """End node follows x0 + direction * waveform(t) (m); its element's directors stay fixed."""
        if end not in (0, -1):
            raise InputError(f"end: got {end!r}; allowed: 0 (first node) or -1 (last node)")
        node = self._node(rod, end)
        element = (0 if node == 0 else self.rods[rod].n_elements - 1) if hold_directors else None
        self._constraints.append(_Constraint(rod, node, element, _direction(direction), _waveform(waveform)))
        return self

    # -- forces -------------------------------------------------------------------------------
    def add_point_force(self, rod: int, node: int, direction, waveform: Waveform) -> "System":
        """A force direction * waveform(t) (N) on one node."""
        self._forces.append(_PointForce(rod, self._node(rod, node), _direction(direction), _waveform(waveform)))
        return self

    def add_slender_body_drag(self, rod: int, viscosity_pa_s: float, length_m: float | None = None,
                              held_first_element: bool = False, per_element_radius: bool = False,
                              element_velocity: str = "mean") -> "System":
        """Eq. S8 on every element of a rod: f = -zeta_perp (I - t t / 2) v per length.

        zeta_perp = 4 pi mu / ln(L / r) with r the rod's length-averaged radius (per_element_radius:
        each element's own radius, as PyElastica's SlenderBodyTheory takes it) and L = length_m,
        by default the rod's rest length (pass the free length for a rod with a held element).
        held_first_element: the rod's first element straddles the base it is held at, as
        `builders.cantilever_tail` builds it, so only its outer half is in the fluid; its drag is
        halved (the half behind the base lies inside whatever holds the rod).
        element_velocity: v of an element is its two nodes' "mean" velocity, or their "mass"-weighted
        mean (PyElastica's SlenderBodyTheory).
        """
        r = self._rod(rod)
        if element_velocity not in ("mean", "mass"):
            raise InputError(f"element_velocity: got {element_velocity!r}; allowed: 'mean' or 'mass'")
        m = r.node_mass_kg
        self._sbt_weight[rod] = 0.5 if element_velocity == "mean" else m[:-1] / (m[:-1] + m[1:])
        length = r.length_m if length_m is None else positive("length_m", length_m, unit="m")
        if per_element_radius:
            zeta = np.array([geometry.slender_body_perpendicular_drag(viscosity_pa_s, length, float(re))
                             for re in r.radius_m])
        else:
            radius = float(np.sum(r.radius_m * r.rest_lengths) / r.length_m)
            zeta = np.full(r.n_elements, geometry.slender_body_perpendicular_drag(viscosity_pa_s, length, radius))
        if held_first_element:
            zeta[0] *= 0.5
        self._sbt[rod] = zeta
        return self

    def add_rod_damping(self, rod: int, rate_1_per_s: float, rotational_n_m_s=0.0) -> "System":
        """Linear damping of one rod, integrated implicitly as the Stokes spheres (S9) are:
        -rate m_i v_i on each of its nodes and -c_e omega_e on each element, c_e in N m s (one value,
        or one per element). Unlike set_damping, it leaves the system's other rods undamped."""
        r = self._rod(rod)
        rate = positive("rate_1_per_s", rate_1_per_s, unit="1/s", allow_zero=True)
        c = np.broadcast_to(np.asarray(rotational_n_m_s, dtype=float), (r.n_elements,)) \
            if np.ndim(rotational_n_m_s) == 0 else finite("rotational_n_m_s", rotational_n_m_s, shape=(r.n_elements,))
        if np.any(c < 0):
            raise InputError("rotational_n_m_s: must be >= 0 (N m s)")
        m = r.node_mass_kg
        for node in range(r.n_elements + 1):
            element = min(node, r.n_elements - 1)
            rot = float(c[node]) if node < r.n_elements else 0.0
            self._spheres.append(_Sphere(rod, node, element, rate * float(m[node]), rot))
        return self

    def add_stokes_sphere(self, rod: int, node: int, sphere_radius_m: float, viscosity_pa_s: float) -> "System":
        """Eq. S9 on one node, -6 pi mu R v, and rotational drag -8 pi mu R^3 omega on its element."""
        radius = positive("sphere_radius_m", sphere_radius_m, unit="m")
        mu = positive("viscosity_pa_s", viscosity_pa_s, unit="Pa s")
        n = self._node(rod, node)
        element = min(n, self.rods[rod].n_elements - 1)
        self._spheres.append(_Sphere(rod, n, element, geometry.stokes_drag_coefficient(mu, radius),
                                     geometry.stokes_rotational_drag_coefficient(mu, radius)))
        return self

    # -- joints, muscles, contact -----------------------------------------------------------
    def add_joint(self, rod_a: int, node_a: int, rod_b: int, node_b: int, *, element_a: int | None = None,
                  element_b: int | None = None, rigid: bool = True, offset_m=None,
                  stiffness_n_per_m: float | None = None, damping_n_s_per_m: float | None = None,
                  rotational_stiffness_n_m_per_rad: float | None = None, drive: Waveform | None = None,
                  drive_offset_m=(0.0, 0.0, 0.0), drive_rotation_rad=(0.0, 0.0, 0.0)) -> "System":
        """Hold node_b of rod_b at node_a of rod_a plus an offset carried by element_a's frame.

        Force on node_b: k (x_a + Q_a^T o - x_b) + nu (v_a + Q_a^T(omega_a x o + o') - v_b),
        and its opposite (with the torque of the offset) on rod_a. rigid=True also holds element_b's
        orientation relative to element_a: torque -kt phi, phi the rotation vector of
        Q_b (C0 R(t) Q_a)^T, C0 the relative rotation in the reference configuration.
        offset_m (lab frame, default: node_b - node_a as built) is constant; a drive waveform w(t)
        adds w(t) * drive_offset_m to it and turns element_b by the rotation vector
        w(t) * drive_rotation_rad (both given in the lab frame of the reference configuration and
        carried with element_a). Elements default to the ones at the nodes; stiffnesses default to
        the softer adjoining element's EA / l0 (x JOINT_STIFFNESS_FACTOR) and EI / l0
        (x JOINT_ROTATIONAL_FACTOR), damping to sqrt(k m) with m the lighter node's mass.
        """
        ra, rb = self._rod(rod_a), self._rod(rod_b)
        na, nb = self._node(rod_a, node_a), self._node(rod_b, node_b)
        ea = self._element(rod_a, na if element_a is None else element_a)
        eb = self._element(rod_b, nb if element_b is None else element_b)
        la, lb = ra.rest_lengths[ea], rb.rest_lengths[eb]
        k_def = JOINT_STIFFNESS_FACTOR * min(ra.shear_stretch_stiffness_n[ea, 2] / la,
                                             rb.shear_stretch_stiffness_n[eb, 2] / lb)
        kt_def = JOINT_ROTATIONAL_FACTOR * min(ra.element_bend_stiffness_n_m2[ea].min() / la,
                                               rb.element_bend_stiffness_n_m2[eb].min() / lb)
        k = k_def if stiffness_n_per_m is None else positive("stiffness_n_per_m", stiffness_n_per_m, unit="N/m")
        kt = kt_def if rotational_stiffness_n_m_per_rad is None else positive(
            "rotational_stiffness_n_m_per_rad", rotational_stiffness_n_m_per_rad, unit="N m/rad", allow_zero=True)
        m_min = min(ra.node_mass_kg[na], rb.node_mass_kg[nb])
        nu = float(np.sqrt(k * m_min)) if damping_n_s_per_m is None else positive(
            "damping_n_s_per_m", damping_n_s_per_m, unit="N s/m", allow_zero=True)
        offset = rb.positions[nb] - ra.positions[na] if offset_m is None else finite("offset_m", offset_m, shape=(3,))
        if drive is not None:
            _waveform(drive)
        self._joints.append(_Joint(rod_a, na, ea, rod_b, nb, eb if rigid else None, k, nu, kt if rigid else 0.0,
                                   np.asarray(offset, float), drive,
                                   finite("drive_offset_m", drive_offset_m, shape=(3,)),
                                   finite("drive_rotation_rad", drive_rotation_rad, shape=(3,))))
        return self

    def add_muscle(self, rod: int, force: Waveform, share: float = 1.0, cancel_elasticity: bool = True) -> "System":
        """Make a rod a muscle (Eqs. S5-S6): a tension share * F_out(t) + E_m A0 eps / (1 - eps)
        along each of its elements, eps = 1 - L / L0 the rod's contraction (positive when
        shorter). The second term cancels the rod's own axial elasticity, so the rod delivers
        F_out to whatever holds its ends; `force` is F_out(t) in N (a GaussianPulseTrain for S6),
        `share` the part carried by this rod of a bundle. cancel_elasticity=False leaves the
        second term out: the tension is share * F_out(t) alone and the rod keeps its elasticity
        (PyElastica's muscular flagellum)."""
        self._rod(rod)
        if not isinstance(cancel_elasticity, bool):
            raise InputError(f"cancel_elasticity: got {cancel_elasticity!r}; allowed: True or False")
        self._muscles.append(_Muscle(rod, _waveform(force), positive("share", share, allow_zero=True),
                                     cancel_elasticity))
        return self

    def anchor_muscle(self, muscle_rod: int, rod: int, elements: tuple[int, int], *, stiffness_n_per_m: float,
                      arm_m: float, normal=(0.0, 0.0, 1.0)) -> "System":
        """Anchor a muscle's two end nodes beside two elements of another rod, as in the muscular
        flagellum of Zhang et al. 2019 (PyElastica's `MuscularFlagellaConnection`).

        The anchor of element e sits at its centre plus arm_m along t_e x n (t_e its tangent, n the
        plane's normal, fixed in the lab); a spring k (x_end - anchor) pulls the muscle's end node
        to it. The rod does not take the springs' forces: it takes their moment about its centre
        line in the plane, M = n . (a_0 x f_0) - n . (a_1 x f_1) (a the arms, f the springs' pulls),
        as the couples +M/4 n on the first element and -M/4 n on the second. The muscle is the
        rod last made one with add_muscle on `muscle_rod`."""
        target = self._rod(rod)
        mine = [m for m in self._muscles if m.rod == muscle_rod]
        if not mine:
            raise InputError(f"muscle_rod: rod {muscle_rod!r} is not a muscle; call add_muscle on it first")
        if rod == muscle_rod:
            raise InputError("rod: a muscle cannot be anchored beside itself; give another rod")
        if len(elements) != 2:
            raise InputError(f"elements: got {elements!r}; allowed: two element indices (first node, last node)")
        els = tuple(self._element(rod, int(e)) for e in elements)
        for e, given in zip(els, elements):
            if int(given) >= target.n_elements or int(given) < 0:
                raise InputError(f"elements: got {elements!r}; allowed range 0..{target.n_elements - 1}")
        mine[-1].anchor = _MuscleAnchor(rod, els, positive("stiffness_n_per_m", stiffness_n_per_m, unit="N/m"),
                                        positive("arm_m", arm_m, unit="m"), _direction(normal))
        return self

    def add_contact(self, rod_a: int, rod_b: int, *, elements_a=None, elements_b=None,
                    stiffness_kg_per_s2: float = 1e5, damping_kg_per_s: float = 1e-3) -> "System":
        """Eq. S7 between the elements of two rods (ranges (start, stop), default all):
        F = H(eps) [k eps - gamma (v_a - v_b) . n] n on a (and -F on b), eps = r_a + r_b - d,
        d the minimum distance between the two segments and n the unit vector from b to a, applied
        at the closest points and split linearly to the segments' nodes."""
        if rod_a == rod_b:
            raise InputError("rod_b: contact within one rod is not supported; give two different rods")
        ranges = []
        for name, rod, rng in (("elements_a", rod_a, elements_a), ("elements_b", rod_b, elements_b)):
            n = self._rod(rod).n_elements
            lo, hi = (0, n) if rng is None else (int(rng[0]), int(rng[1]))
            if not 0 <= lo < hi <= n:
                raise InputError(f"{name}: got {rng!r}; allowed: (start, stop) with 0 <= start < stop <= {n}")
            ranges.append((lo, hi))
        self._contacts.append(_Contact(rod_a, ranges[0], rod_b, ranges[1],
                                       positive("stiffness_kg_per_s2", stiffness_kg_per_s2, unit="kg/s^2", allow_zero=True),
                                       positive("damping_kg_per_s", damping_kg_per_s, unit="kg/s", allow_zero=True)))
        return self

    def _element(self, rod: int, element: int) -> int:
        n = self.rods[rod].n_elements
        if not isinstance(element, (int, np.integer)) or not 0 <= element <= n:
            raise InputError(f"element: got {element!r}; allowed range 0..{n - 1} for rod {self.rods[rod].name!r}")
        return min(int(element), n - 1)

    def set_damping(self, rate_1_per_s: float) -> "System":
        """Linear damping -rate * m v on every node and -rate * J omega on every element."""
        self.damping_rate_1_per_s = positive("damping_rate_1_per_s", rate_1_per_s, unit="1/s", allow_zero=True)
        return self

    # -- shape --------------------------------------------------------------------------------
    def signature(self) -> tuple:
        """What must match for systems to share one batch."""
        return (tuple(r.n_elements for r in self.rods),
                tuple((c.rod, c.node, c.element) for c in self._constraints),
                tuple((f.rod, f.node) for f in self._forces),
                tuple((s.rod, s.node) for s in self._spheres),
                tuple((j.rod_a, j.node_a, j.elem_a, j.rod_b, j.node_b, j.elem_b, j.drive is None) for j in self._joints),
                tuple((m.rod, None if m.anchor is None else (m.anchor.rod, m.anchor.elements)) for m in self._muscles),
                tuple((c.rod_a, c.elems_a, c.rod_b, c.elems_b) for c in self._contacts))


def _direction(v) -> np.ndarray:
    v = finite("direction", v, shape=(3,))
    norm = np.linalg.norm(v)
    if norm == 0:
        raise InputError("direction: must be a non-zero 3-vector")
    return v / norm


def _waveform(w) -> Waveform:
    if not isinstance(w, Waveform):
        raise InputError(f"waveform: expected a taichi_rods.model.waveforms.Waveform, got {type(w).__name__}")
    return w


@dataclass
class Model:
    """Frozen arrays for B systems of one shape. Leading axis of every float array: the batch."""

    rod_names: list[str]
    rod_node_start: np.ndarray               # (R,) first global node of each rod
    rod_elem_start: np.ndarray               # (R,)
    rod_n_elems: np.ndarray                  # (R,)
    elem_rod: np.ndarray                     # (E,) int32
    vor_left: np.ndarray                     # (V,) int32, global element left of each Voronoi region
    node_mass: np.ndarray                    # (B, N)
    element_params: np.ndarray               # (B, E, ELEMENT.count) (layouts.py names the columns)
    voronoi_params: np.ndarray               # (B, V, VORONOI.count)
    positions: np.ndarray                    # (B, N, 3) initial
    directors: np.ndarray                    # (B, E, 3, 3) initial
    constraint_index: np.ndarray             # (C, CONSTRAINT_INDEX.count) int32 (layouts.py)
    constraint_params: np.ndarray            # (B, C, CONSTRAINT.count)
    force_index: np.ndarray                  # (P, FORCE_INDEX.count) int32
    force_params: np.ndarray                 # (B, P, FORCE.count)
    sphere_index: np.ndarray                 # (S, SPHERE_INDEX.count) int32
    sphere_params: np.ndarray                # (B, S, SPHERE.count)
    waveform_params: np.ndarray              # (B, W, N_PARAMS)
    waveform_tables: np.ndarray              # (B, W, T)
    system_params: np.ndarray                # (B, SYSTEM.count)
    n_constraints: int
    n_forces: int
    n_spheres: int
    joint_index: np.ndarray = None           # (J, JOINT_INDEX.count) int32
    joint_params: np.ndarray = None          # (B, J, JOINT.count)
    muscle_index: np.ndarray = None          # (M, MUSCLE_INDEX.count) int32
    muscle_params: np.ndarray = None         # (B, M, MUSCLE.count)
    contact_index: np.ndarray = None         # (K, CONTACT_INDEX.count) int32
    contact_params: np.ndarray = None        # (B, K, CONTACT.count)
    n_joints: int = 0
    n_muscles: int = 0
    n_contacts: int = 0

    @property
    def batch(self) -> int:
        return self.node_mass.shape[0]

    @property
    def n_nodes(self) -> int:
        return self.node_mass.shape[1]

    @property
    def n_elements(self) -> int:
        return self.element_params.shape[1]

    def state(self) -> State:
        """The initial State (state.py): the reference positions and directors, at rest, step 0."""
        return State(self.positions.copy(), np.zeros_like(self.positions), self.directors.copy(),
                     np.zeros((self.batch, self.n_elements, 3)))

    def rod_nodes(self, rod: int | str) -> slice:
        """Slice of global node indices belonging to a rod (by index or name)."""
        i = self.rod_names.index(rod) if isinstance(rod, str) else rod
        s = int(self.rod_node_start[i])
        return slice(s, s + int(self.rod_n_elems[i]) + 1)

    def rod_elements(self, rod: int | str) -> slice:
        """Slice of global element indices belonging to a rod (by index or name)."""
        i = self.rod_names.index(rod) if isinstance(rod, str) else rod
        s = int(self.rod_node_start[i]) - i  # every rod before it has one node more than elements
        return slice(s, s + int(self.rod_n_elems[i]))

    def rod_of_node(self, node: int) -> str:
        i = int(np.searchsorted(self.rod_node_start, node, side="right") - 1)
        return self.rod_names[i]

    @classmethod
    def stack(cls, systems: list[System] | System) -> "Model":
        """Freeze systems of identical shape into one batch."""
        if isinstance(systems, System):
            systems = [systems]
        if not systems:
            raise InputError("systems: need at least one system")
        for i, s in enumerate(systems):
            if not s.rods:
                raise InputError(f"systems[{i}]: has no rods")
            if s.signature() != systems[0].signature():
                raise InputError(f"systems[{i}]: shape differs from systems[0] (rods' element counts, "
                                 "constraints, point forces, spheres, joints, muscles and contacts must match "
                                 "to share a batch)")
        first = systems[0]
        n_el = np.array([r.n_elements for r in first.rods])
        elem_start = np.concatenate([[0], np.cumsum(n_el)[:-1]])
        node_start = elem_start + np.arange(len(n_el))
        elem_rod = np.repeat(np.arange(len(n_el)), n_el).astype(np.int32)
        vor_left = np.concatenate([elem_start[r] + np.arange(n_el[r] - 1) for r in range(len(n_el))]).astype(np.int32)

        def glob_node(c_rod, node):
            return int(node_start[c_rod] + node)

        def glob_elem(c_rod, elem):
            return -1 if elem is None else int(elem_start[c_rod] + elem)

        # waveforms: constraints first, then point forces, joint drives, muscles
        n_w = len(first._constraints) + len(first._forces) + len(first._joints) + len(first._muscles)
        w_jnt = len(first._constraints) + len(first._forces)
        w_mus = w_jnt + len(first._joints)
        i32 = np.int32
        con_i = CONSTRAINT_INDEX.table([{"node": glob_node(c.rod, c.node), "element": glob_elem(c.rod, c.element),
                                         "waveform": k} for k, c in enumerate(first._constraints)],
                                       {"node": -1, "element": -1, "waveform": -1}, i32)
        frc_i = FORCE_INDEX.table([{"node": glob_node(f.rod, f.node), "waveform": len(first._constraints) + k}
                                   for k, f in enumerate(first._forces)], {"node": -1, "waveform": -1}, i32)
        sph_i = SPHERE_INDEX.table([{"node": glob_node(s.rod, s.node), "element": glob_elem(s.rod, s.element)}
                                    for s in first._spheres], {"node": -1, "element": -1}, i32)
        jnt_i = JOINT_INDEX.table([{"node_a": glob_node(j.rod_a, j.node_a), "element_a": glob_elem(j.rod_a, j.elem_a),
                                    "node_b": glob_node(j.rod_b, j.node_b), "element_b": glob_elem(j.rod_b, j.elem_b),
                                    "waveform": -1 if j.drive is None else w_jnt + k}
                                   for k, j in enumerate(first._joints)],
                                  {"node_a": -1, "element_a": -1, "node_b": -1, "element_b": -1, "waveform": -1}, i32)
        def anchor(m, end):
            return -1 if m.anchor is None else glob_elem(m.anchor.rod, m.anchor.elements[end])
        mus_i = MUSCLE_INDEX.table([{"first_element": int(elem_start[m.rod]), "elements": int(n_el[m.rod]),
                                     "waveform": w_mus + k, "anchor_0": anchor(m, 0), "anchor_1": anchor(m, 1)}
                                    for k, m in enumerate(first._muscles)],
                                   {"first_element": -1, "elements": 0, "waveform": -1, "anchor_0": -1,
                                    "anchor_1": -1}, i32)
        cnt_i = CONTACT_INDEX.table([{"a_lo": glob_elem(c.rod_a, c.elems_a[0]), "a_hi": glob_elem(c.rod_a, c.elems_a[1] - 1) + 1,
                                      "b_lo": glob_elem(c.rod_b, c.elems_b[0]), "b_hi": glob_elem(c.rod_b, c.elems_b[1] - 1) + 1}
                                     for c in first._contacts], {}, i32)

        per_system = [_freeze_one(s, n_w) for s in systems]
        t_len = max(p["tab"].shape[1] for p in per_system)

        def pad_tab(tab):
            out = np.zeros((tab.shape[0], t_len))
            out[:, : tab.shape[1]] = tab
            return out

        return cls(
            rod_names=[r.name for r in first.rods],
            rod_node_start=node_start.astype(np.int64), rod_elem_start=elem_start.astype(np.int64),
            rod_n_elems=n_el.astype(np.int64), elem_rod=elem_rod, vor_left=vor_left,
            node_mass=np.stack([p["mass"] for p in per_system]),
            element_params=np.stack([p["ep"] for p in per_system]),
            voronoi_params=np.stack([p["vp"] for p in per_system]),
            positions=np.stack([p["x"] for p in per_system]),
            directors=np.stack([p["q"] for p in per_system]),
            constraint_index=con_i, constraint_params=np.stack([p["con_f"] for p in per_system]),
            force_index=frc_i, force_params=np.stack([p["frc_f"] for p in per_system]),
            sphere_index=sph_i, sphere_params=np.stack([p["sph_f"] for p in per_system]),
            waveform_params=np.stack([p["wav"] for p in per_system]),
            waveform_tables=np.stack([pad_tab(p["tab"]) for p in per_system]),
            system_params=np.stack([SYSTEM.pack({"damping": s.damping_rate_1_per_s}) for s in systems]),
            n_constraints=len(first._constraints), n_forces=len(first._forces), n_spheres=len(first._spheres),
            joint_index=jnt_i, joint_params=np.stack([p["jnt_f"] for p in per_system]),
            muscle_index=mus_i, muscle_params=np.stack([p["mus_f"] for p in per_system]),
            contact_index=cnt_i, contact_params=np.stack([p["cnt_f"] for p in per_system]),
            n_joints=len(first._joints), n_muscles=len(first._muscles), n_contacts=len(first._contacts),
        )


def _freeze_one(s: System, n_w: int) -> dict:
    ep, vp = [], []
    for i, r in enumerate(s.rods):
        e = np.zeros((r.n_elements, ELEMENT.count))
        e[:, ELEMENT.l0] = r.rest_lengths
        e[:, ELEMENT.slice("s")] = r.shear_stretch_stiffness_n
        e[:, ELEMENT.slice("j")] = r.mass_second_moment_kg_m2
        e[:, ELEMENT.zeta] = s._sbt.get(i, 0.0)
        e[:, ELEMENT.inv_l0] = 1.0 / r.rest_lengths
        e[:, ELEMENT.slice("inv_j")] = 1.0 / r.mass_second_moment_kg_m2
        e[:, ELEMENT.radius] = r.radius_m
        e[:, ELEMENT.drag_w] = s._sbt_weight.get(i, 0.5)
        ep.append(e)
        v = np.zeros((r.n_elements - 1, VORONOI.count))
        v[:, VORONOI.slice("b")] = r.voronoi_bend_stiffness_n_m2
        v[:, VORONOI.d0] = r.rest_voronoi_lengths
        v[:, VORONOI.slice("k0")] = r.rest_curvature
        v[:, VORONOI.inv_d0] = 1.0 / r.rest_voronoi_lengths
        vp.append(v)
    x = np.concatenate([r.positions for r in s.rods])
    q = np.concatenate([r.directors for r in s.rods])
    node_start = np.concatenate([[0], np.cumsum([r.n_elements + 1 for r in s.rods])[:-1]])
    elem_start = np.concatenate([[0], np.cumsum([r.n_elements for r in s.rods])[:-1]])

    con_f = CONSTRAINT.table([{"x0": x[node_start[c.rod] + c.node], "direction": c.direction,
                               "q0": q[elem_start[c.rod] + (c.element if c.element is not None else 0)]}
                              for c in s._constraints])
    frc_f = FORCE.table([{"direction": f.direction} for f in s._forces])
    sph_f = SPHERE.table([{"translational": sp.translational, "rotational": sp.rotational} for sp in s._spheres])

    def joint_row(j):
        qa = q[elem_start[j.rod_a] + j.elem_a]
        qb = q[elem_start[j.rod_b] + (j.elem_b if j.elem_b is not None else 0)]
        return {"k": j.stiffness, "nu": j.damping, "kt": j.rotational_stiffness, "offset": qa @ j.offset,
                "drive_offset": qa @ j.drive_offset, "drive_rot": qa @ j.drive_rotation, "c0": qb @ qa.T}
    jnt_f = JOINT.table([joint_row(j) for j in s._joints])
    def muscle_row(m):
        row = {"rest_length": s.rods[m.rod].length_m, "share": m.scale, "cancel": float(m.cancel_elasticity)}
        if m.anchor is not None:
            row.update(anchor_k=m.anchor.stiffness, anchor_arm=m.anchor.arm, anchor_normal=m.anchor.normal)
        return row
    mus_f = MUSCLE.table([muscle_row(m) for m in s._muscles])
    cnt_f = CONTACT.table([{"k": c.stiffness, "gamma": c.damping} for c in s._contacts])

    waves = ([c.waveform for c in s._constraints] + [f.waveform for f in s._forces]
             + [j.drive if j.drive is not None else Zero() for j in s._joints] + [m.waveform for m in s._muscles])
    wav = np.zeros((max(n_w, 1), N_PARAMS))
    tabs = [w.samples() for w in waves]
    t_len = max([len(t) for t in tabs if t is not None] + [1])
    tab = np.zeros((max(n_w, 1), t_len))
    for k, w in enumerate(waves):
        wav[k] = w.params()
        if tabs[k] is not None:
            tab[k, : len(tabs[k])] = tabs[k]
    return {"ep": np.concatenate(ep), "vp": np.concatenate(vp), "x": x, "q": q,
            "mass": np.concatenate([r.node_mass_kg for r in s.rods]),
            "con_f": con_f, "frc_f": frc_f, "sph_f": sph_f, "wav": wav, "tab": tab,
            "jnt_f": jnt_f, "mus_f": mus_f, "cnt_f": cnt_f}
