"""A Cosserat rod's reference configuration and material, per element (Ref. 4 discretisation).

n elements join n+1 nodes; element k carries directors Q_k (rows d1, d2, d3; d3 along the
tangent), radius, density and moduli; the n-1 Voronoi regions between elements carry the
bend/twist stiffness. All SI. The constructor validates every field before anything compiles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import finite, per_element, positive
from ..errors import InputError
from .rotations import relative_rotation_vector

SHEAR_CORRECTION = 27.0 / 28.0  # Timoshenko shear coefficient for a circle at Poisson ratio 0.5


def _unit(name: str, v) -> np.ndarray:
    v = finite(name, v, shape=(3,))
    norm = float(np.linalg.norm(v))
    if norm == 0.0:
        raise InputError(f"{name}: must be a non-zero 3-vector")
    return v / norm


def directors_along(positions: np.ndarray, normal) -> np.ndarray:
    """Directors (n,3,3) with d3 along each element's tangent and d1 the normal projected off it."""
    tangents = np.diff(positions, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    n0 = _unit("normal", normal)
    q = np.empty((len(tangents), 3, 3))
    for k, t in enumerate(tangents):
        d1 = n0 - np.dot(n0, t) * t
        norm = np.linalg.norm(d1)
        if norm < 1e-8:
            raise InputError(f"normal: parallel to the tangent of element {k}; choose a normal across the rod")
        d1 /= norm
        q[k] = (d1, np.cross(t, d1), t)
    return q


@dataclass
class Rod:
    """Reference configuration and per-element material of one rod (SI units).

    positions: (n+1, 3) m; directors: (n, 3, 3) rows d1, d2, d3; radius_m, density_kg_m3,
    youngs_modulus_pa, shear_modulus_pa: (n,) per element. The reference configuration is the
    rest configuration (its curvature becomes the rest curvature).

    The section's stiffnesses and inertia follow from the radius and moduli unless set directly
    (`with_section`): shear_stretch_n (n, 3) diag S in N, inertia_kg_m2 (n, 3) diag J in kg m^2,
    bend_twist_n_m2 (n-1, 3) diag B per Voronoi region in N m^2. The mass always follows the radius.
    """

    name: str
    positions: np.ndarray
    directors: np.ndarray
    radius_m: np.ndarray
    density_kg_m3: np.ndarray
    youngs_modulus_pa: np.ndarray
    shear_modulus_pa: np.ndarray
    shear_stretch_n: np.ndarray | None = None
    inertia_kg_m2: np.ndarray | None = None
    bend_twist_n_m2: np.ndarray | None = None

    def __post_init__(self):
        self.positions = finite(f"{self.name}.positions", self.positions)
        if self.positions.ndim != 2 or self.positions.shape[1] != 3 or len(self.positions) < 3:
            raise InputError(f"{self.name}.positions: expected shape (n+1, 3) with n >= 2, got {self.positions.shape}")
        n = self.n_elements
        self.directors = finite(f"{self.name}.directors", self.directors, shape=(n, 3, 3))
        for k, q in enumerate(self.directors):
            if not np.allclose(q @ q.T, np.eye(3), atol=1e-10) or np.linalg.det(q) < 0:
                raise InputError(f"{self.name}.directors[{k}]: not a proper rotation matrix")
        self.radius_m = per_element(f"{self.name}.radius_m", self.radius_m, n, unit="m")
        self.density_kg_m3 = per_element(f"{self.name}.density_kg_m3", self.density_kg_m3, n, unit="kg/m^3")
        self.youngs_modulus_pa = per_element(f"{self.name}.youngs_modulus_pa", self.youngs_modulus_pa, n, unit="Pa")
        self.shear_modulus_pa = per_element(f"{self.name}.shear_modulus_pa", self.shear_modulus_pa, n, unit="Pa")
        lengths = np.linalg.norm(np.diff(self.positions, axis=0), axis=1)
        if np.any(lengths <= 0):
            raise InputError(f"{self.name}.positions: element {int(np.argmin(lengths))} has zero length")
        tangents = np.diff(self.positions, axis=0) / lengths[:, None]
        misalign = np.abs(np.einsum("kj,kj->k", self.directors[:, 2, :], tangents) - 1.0)
        if np.any(misalign > 1e-8):
            raise InputError(f"{self.name}.directors: d3 of element {int(np.argmax(misalign))} is not along its tangent")
        for field_name, rows, unit in (("shear_stretch_n", n, "N"), ("inertia_kg_m2", n, "kg m^2"),
                                       ("bend_twist_n_m2", n - 1, "N m^2")):
            value = getattr(self, field_name)
            if value is not None:
                value = finite(f"{self.name}.{field_name}", value, shape=(rows, 3))
                if np.any(value <= 0):
                    raise InputError(f"{self.name}.{field_name}: every entry must be > 0 ({unit})")
                setattr(self, field_name, value)

    def with_section(self, *, shear_stretch_n=None, inertia_kg_m2=None, bend_twist_n_m2=None) -> "Rod":
        """A copy whose diag S (n, 3, N), diag J (n, 3, kg m^2) or diag B per Voronoi region
        (n-1, 3, N m^2) are the given ones instead of those from the radius (None: keep)."""
        import dataclasses

        def pick(new, old):
            return old if new is None else new
        return dataclasses.replace(self, shear_stretch_n=pick(shear_stretch_n, self.shear_stretch_n),
                                   inertia_kg_m2=pick(inertia_kg_m2, self.inertia_kg_m2),
                                   bend_twist_n_m2=pick(bend_twist_n_m2, self.bend_twist_n_m2))

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_centerline(cls, positions, *, radius_m, density_kg_m3, youngs_modulus_pa,
                        shear_modulus_pa=None, poisson_ratio: float = 0.5, normal=(0.0, 0.0, 1.0),
                        name: str = "rod") -> "Rod":
        """A rod through the given node positions (m); d1 follows `normal` projected off each tangent."""
        positions = finite(f"{name}.positions", positions)
        if positions.ndim != 2 or positions.shape[1] != 3 or len(positions) < 3:
            raise InputError(f"{name}.positions: expected shape (n+1, 3) with n >= 2, got {positions.shape}")
        n = len(positions) - 1
        e = per_element(f"{name}.youngs_modulus_pa", youngs_modulus_pa, n, unit="Pa")
        if shear_modulus_pa is None:
            if not (-1.0 < poisson_ratio <= 0.5):
                raise InputError(f"{name}.poisson_ratio: got {poisson_ratio}; allowed range (-1, 0.5]")
            shear_modulus_pa = e / (2.0 * (1.0 + poisson_ratio))
        return cls(name, positions, directors_along(positions, normal), radius_m, density_kg_m3, e, shear_modulus_pa)

    @classmethod
    def straight(cls, *, n_elements: int, length_m: float, radius_m, density_kg_m3, youngs_modulus_pa,
                 shear_modulus_pa=None, poisson_ratio: float = 0.5, start_m=(0.0, 0.0, 0.0),
                 direction=(1.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0), name: str = "rod") -> "Rod":
        """A straight rod of n_elements equal elements from start_m along direction."""
        if not isinstance(n_elements, (int, np.integer)) or n_elements < 2:
            raise InputError(f"{name}.n_elements: got {n_elements!r}; allowed: an integer >= 2")
        length = positive(f"{name}.length_m", length_m, unit="m")
        d = _unit(f"{name}.direction", direction)
        start = finite(f"{name}.start_m", start_m, shape=(3,))
        positions = start + np.linspace(0.0, length, n_elements + 1)[:, None] * d
        return cls.from_centerline(positions, radius_m=radius_m, density_kg_m3=density_kg_m3,
                                   youngs_modulus_pa=youngs_modulus_pa, shear_modulus_pa=shear_modulus_pa,
                                   poisson_ratio=poisson_ratio, normal=normal, name=name)

    # -- derived quantities -------------------------------------------------------------------
    @property
    def n_elements(self) -> int:
        return len(self.positions) - 1

    @property
    def rest_lengths(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.positions, axis=0), axis=1)

    @property
    def length_m(self) -> float:
        return float(self.rest_lengths.sum())

    @property
    def area_m2(self) -> np.ndarray:
        return np.pi * self.radius_m**2

    @property
    def second_moments_m4(self) -> np.ndarray:
        """(n, 3): I1 = I2 = pi r^4 / 4, I3 = 2 I1 (polar)."""
        i1 = self.area_m2**2 / (4.0 * np.pi)
        return np.stack([i1, i1, 2.0 * i1], axis=1)

    @property
    def element_mass_kg(self) -> np.ndarray:
        return self.density_kg_m3 * self.area_m2 * self.rest_lengths

    @property
    def node_mass_kg(self) -> np.ndarray:
        m = np.zeros(self.n_elements + 1)
        m[:-1] += 0.5 * self.element_mass_kg
        m[1:] += 0.5 * self.element_mass_kg
        return m

    @property
    def mass_second_moment_kg_m2(self) -> np.ndarray:
        """(n, 3) diagonal of rho I l0 per element (or the one set by with_section)."""
        if self.inertia_kg_m2 is not None:
            return self.inertia_kg_m2
        return (self.density_kg_m3 * self.rest_lengths)[:, None] * self.second_moments_m4

    @property
    def shear_stretch_stiffness_n(self) -> np.ndarray:
        """(n, 3) diagonal of S: alpha_c G A, alpha_c G A, E A (or the one set by with_section)."""
        if self.shear_stretch_n is not None:
            return self.shear_stretch_n
        ga = SHEAR_CORRECTION * self.shear_modulus_pa * self.area_m2
        return np.stack([ga, ga, self.youngs_modulus_pa * self.area_m2], axis=1)

    @property
    def element_bend_stiffness_n_m2(self) -> np.ndarray:
        """(n, 3) diagonal of B per element: E I1, E I2, G I3."""
        i = self.second_moments_m4
        return np.stack([self.youngs_modulus_pa * i[:, 0], self.youngs_modulus_pa * i[:, 1],
                         self.shear_modulus_pa * i[:, 2]], axis=1)

    @property
    def voronoi_bend_stiffness_n_m2(self) -> np.ndarray:
        """(n-1, 3): rest-length-weighted average of the two neighbouring elements' B (or the one
        set by with_section)."""
        if self.bend_twist_n_m2 is not None:
            return self.bend_twist_n_m2
        b, l0 = self.element_bend_stiffness_n_m2, self.rest_lengths
        return (b[1:] * l0[1:, None] + b[:-1] * l0[:-1, None]) / (l0[1:] + l0[:-1])[:, None]

    @property
    def rest_voronoi_lengths(self) -> np.ndarray:
        l0 = self.rest_lengths
        return 0.5 * (l0[1:] + l0[:-1])

    @property
    def rest_curvature(self) -> np.ndarray:
        """(n-1, 3) curvature of the reference configuration, in the local frame (1/m)."""
        q = self.directors
        k = np.array([relative_rotation_vector(q[i + 1], q[i]) for i in range(self.n_elements - 1)])
        return k / self.rest_voronoi_lengths[:, None]
