"""The column layout of every parameter row of a Model, each declared once by name.

A Model (system.py) packs each feature's constants into rows of one width: a float row per
element, per Voronoi region, per joint, ... and an int32 index row per feature. Each `Row` below
names its columns in order with their widths; a column's offset follows from those before it,
and named parts of a column (the stretch stiffness EA is component 2 of the shear/stretch
stiffness S) are offsets too. The kernels index with these names only (`ep[b, i, ELEMENT.s]`),
which Taichi reads as compile-time integers, and `Model.stack` fills the rows through the same
names, so a column is added or moved in one place.

Vectors (3 columns) are in the element's material frame unless a comment says otherwise;
rotations (9 columns) are row-major 3 x 3 matrices.
"""
from __future__ import annotations

import numpy as np


class Row:
    """Named columns of one parameter row: `row.<name>` is the first column of the named field,
    `row.slice(name)` its columns, `row.count` the width of the row."""

    def __init__(self, what: str, *fields: tuple, parts: dict[str, tuple[str, int]] | None = None):
        self.what = what
        self._slices: dict[str, slice] = {}
        offset = 0
        for name, width in fields:
            if name in self._slices or hasattr(type(self), name):
                raise ValueError(f"{what}: column {name!r} declared twice or shadows an attribute")
            self._slices[name] = slice(offset, offset + width)
            setattr(self, name, offset)
            offset += width
        for name, (field, component) in (parts or {}).items():
            s = self._slices[field]
            if not 0 <= component < s.stop - s.start:
                raise ValueError(f"{what}: part {name!r} is outside column {field!r}")
            setattr(self, name, s.start + component)
        self.count = offset

    def slice(self, name: str) -> slice:
        return self._slices[name]

    def pack(self, values: dict, dtype=np.float64) -> np.ndarray:
        """One row from {column name: value or vector}; a column not given is 0."""
        unknown = set(values) - set(self._slices)
        if unknown:
            raise KeyError(f"{self.what}: no column named {sorted(unknown)}")
        row = np.zeros(self.count, dtype=dtype)
        for name, value in values.items():
            row[self._slices[name]] = np.ravel(value)
        return row

    def table(self, rows: list[dict], empty: dict | None = None, dtype=np.float64) -> np.ndarray:
        """(max(len(rows), 1), count): the packed rows, or the one row `empty` when there are none."""
        return np.stack([self.pack(r, dtype) for r in rows] or [self.pack(empty or {}, dtype)])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._slices)

    def __repr__(self) -> str:
        cols = ", ".join(f"{n}[{s.start}:{s.stop}]" for n, s in self._slices.items())
        return f"Row({self.what}: {cols}; {self.count} columns)"


# -- float rows, (B, n, count) ----------------------------------------------------------------
# (reciprocals are stored so that the kernels multiply instead of dividing)
ELEMENT = Row("element parameters",
              ("l0", 1),       # rest length (m)
              ("s", 3),        # shear/shear/stretch stiffness diag(GA, GA, EA) (N)
              ("j", 3),        # mass second moment of the element (kg m^2)
              ("zeta", 1),     # zeta_perp of Eq. S8 (N s/m^2); 0 without drag
              ("inv_l0", 1),   # 1 / l0 (1/m)
              ("inv_j", 3),    # 1 / j
              ("radius", 1),   # element radius (m)
              ("drag_w", 1),   # weight of the first node's velocity in S8's element velocity (1/2: the mean)
              parts={"ea": ("s", 2)})
VORONOI = Row("Voronoi-region parameters",
              ("b", 3),        # bend/twist stiffness diag(EI, EI, GJ) (N m^2)
              ("d0", 1),       # rest Voronoi length (m)
              ("k0", 3),       # rest curvature (1/m)
              ("inv_d0", 1))   # 1 / d0
JOINT = Row("joint parameters",  # vectors in element a's frame
            ("k", 1),              # linear stiffness (N/m)
            ("nu", 1),             # linear damping (N s/m)
            ("kt", 1),             # rotational stiffness (N m)
            ("offset", 3),         # attachment point from node a (m)
            ("drive_offset", 3),   # direction of the driven displacement (m per waveform unit)
            ("drive_rot", 3),      # axis of the driven rotation (rad per waveform unit)
            ("c0", 9))             # rest relative rotation Q_b Q_a^T
CONSTRAINT = Row("constraint parameters",
                 ("x0", 3),          # held position of the node (m), lab frame
                 ("direction", 3),   # direction of the prescribed displacement (m per waveform unit)
                 ("q0", 9))          # held directors of the element
FORCE = Row("point-force parameters", ("direction", 3))  # force per waveform unit (N), lab frame
SPHERE = Row("Stokes-sphere parameters",
             ("translational", 1),  # 6 pi mu R (N s/m), Eq. S9
             ("rotational", 1))     # 8 pi mu R^3 (N m s), Eq. S9
MUSCLE = Row("muscle parameters",
             ("rest_length", 1),    # L0 of Eq. S5 (m)
             ("share", 1),          # this rod's share of the bundle's force
             ("cancel", 1),         # 1: Eq. S5's E_m A0 eps / (1 - eps) cancels the rod's elasticity; 0: not
             ("anchor_k", 1),       # stiffness of the springs to the side anchors (N/m)
             ("anchor_arm", 1),     # the anchors' distance from the other rod's centre line (m)
             ("anchor_normal", 3))  # the plane's normal n; the anchors lie along t x n
CONTACT = Row("contact parameters",
              ("k", 1),             # k of Eq. S7 (kg/s^2)
              ("gamma", 1))         # gamma of Eq. S7 (kg/s)
SYSTEM = Row("system parameters",
             ("damping", 1))        # damping rate gamma (1/s) of -gamma m v and -gamma J omega

# -- int32 index rows, (n, count): global node and element indices; -1 for none ---------------
CONSTRAINT_INDEX = Row("constraint index", ("node", 1), ("element", 1), ("waveform", 1))
FORCE_INDEX = Row("point-force index", ("node", 1), ("waveform", 1))
SPHERE_INDEX = Row("Stokes-sphere index", ("node", 1), ("element", 1))
JOINT_INDEX = Row("joint index", ("node_a", 1), ("element_a", 1), ("node_b", 1),
                  ("element_b", 1),    # -1: a pin, no rotational coupling
                  ("waveform", 1))     # the drive, -1 for none
MUSCLE_INDEX = Row("muscle index", ("first_element", 1), ("elements", 1), ("waveform", 1),
                   ("anchor_0", 1), ("anchor_1", 1))  # elements the end nodes are anchored beside, -1 for none
CONTACT_INDEX = Row("contact index",   # elements [a_lo, a_hi) against [b_lo, b_hi)
                    ("a_lo", 1), ("a_hi", 1), ("b_lo", 1), ("b_hi", 1))
PART = Row("part of a system (solver/partition.py)",
           ("n_lo", 1), ("n_hi", 1),   # nodes [n_lo, n_hi)
           ("e_lo", 1), ("e_hi", 1),   # elements [e_lo, e_hi)
           ("e_ext", 1),               # the element below e_lo whose force reaches node n_lo
           ("k_lo", 1), ("k_hi", 1))   # Voronoi regions [k_lo, k_hi)

# -- the State's int32 status row, (B, count) -------------------------------------------------
STATUS = Row("run status",
             ("stopped", 1),   # 1 once the system went unstable (it is then no longer advanced)
             ("step", 1))      # the step of its launch at which it did

# -- the implicit step's int32 Newton row per system, (B, count) (solver/residual.py) ---------
NEWTON = Row("Newton iteration of a step",
             ("status", 1),          # residual.RUNNING, DONE, WANTS_JACOBIAN, NOT_FINITE or NOT_CONVERGED
             ("has_residual", 1),    # 1: r holds the residual at the current iterate
             ("fresh", 1),           # 1: the factors are the Jacobian at the current iterate
             ("made_before", 1),     # 1: they are the Jacobian at the iterate before
             ("wants_jacobian", 1),  # 1: form the Jacobian at the current iterate before the next solve
             ("iterations", 1),      # Newton iterations of this step
             ("cut_iterations", 1),  # of which the update was cut to MAX_MOVE
             ("evaluations", 1),     # residual evaluations of this step
             ("entity", 1))          # where it failed: node i < N, element i - N
