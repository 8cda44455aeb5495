"""The muscular flagellum of Zhang et al., Nat. Commun. 2019, as PyElastica's own example
`examples/MuscularFlagella/` sets it up, built with taichi-rods' API (SI units).

A PDMS body of 18 elements (the first 4 the head, radius 20 um; the tail 7 um) whose tail takes
its shear, stretch, bending and rotational inertia from a 5.3 um reference radius (Aydin et al.,
PNAS 2019), its mass from its own radius; a 2-element muscle rod whose end nodes are held by
springs beside body elements 4 and 5, 5.3 um off the centre line; a muscle tension
12 uN |sin(2 pi 1.8 t)| along the muscle's elements, the muscle's own elasticity kept; the
muscle's linear damping; slender-body drag on the body at 1.2 mPa s, each element with its own
radius and the mass-weighted mean of its nodes' velocities. Where this differs from PyElastica's example, and why, is in
docs/validation-notes.md ("muscular-flagella").
"""
from __future__ import annotations

import math

import numpy as np

from taichi_rods.model.rod import Rod
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Tabulated

N_BODY, N_HEAD = 18, 4
BODY_LENGTH_M = 1.927e-3
BODY_DENSITY_KG_M3 = 965.0
BODY_YOUNGS_MODULUS_PA = 3.86e6
POISSON_RATIO = 0.5  # the example's shear modulus is E / (1 + nu)
HEAD_RADIUS_M, TAIL_RADIUS_M = 20e-6, 7e-6
REFERENCE_RADIUS_M = 5.3e-6
TAIL_SHEAR_CORRECTION = 4.0 / 3.0  # the example's, on the tail only (the head keeps 27/28)
N_MUSCLE = 2
MUSCLE_LENGTH_M = 0.10756e-3
MUSCLE_RADIUS_M = 10e-6
MUSCLE_DENSITY_KG_M3 = 260.0
MUSCLE_YOUNGS_MODULUS_PA = 3.0e4
ANCHOR_ELEMENTS = (4, 5)
ANCHOR_STIFFNESS_N_PER_M = 0.38
ANCHOR_ARM_M = 5.3e-6
MUSCLE_AMPLITUDE_N = 12e-6
MUSCLE_FREQUENCY_HZ = 1.8
MUSCLE_DAMPING_1_PER_S = 1e-6 / 2.6e-4 / (math.pi * 0.01 ** 2)  # the example's nu, from its mm/g/s values
# The example's muscle damper turns omega down at nu m_e / J_e per second with m_e and J_e in g and
# g mm^2: a rate that depends on the unit of length. It is kept as it ran there, i.e. a couple
# c_e = nu m_e (1 mm)^2 per element.
DAMPER_LENGTH_UNIT_M = 1e-3
VISCOSITY_PA_S = 1.2e-3
START_HEIGHT_M = 0.1e-3
PEER_TIME_STEP_S = 5e-8
FINAL_TIME_S = 6.5
MID_NODE = 9  # the body's middle node: the point PyElastica's example compares with its C++ data
SAMPLES_PER_HALF_PERIOD = 2000  # the tabulated |sin|'s grid: its kinks fall on samples


def shear_modulus(youngs_modulus_pa: float) -> float:
    return youngs_modulus_pa / (1.0 + POISSON_RATIO)


def body_rod() -> Rod:
    """The body: head and tail radii; the tail's S, J and B at the reference radius."""
    radius = np.full(N_BODY, TAIL_RADIUS_M)
    radius[:N_HEAD] = HEAD_RADIUS_M
    e, g = BODY_YOUNGS_MODULUS_PA, shear_modulus(BODY_YOUNGS_MODULUS_PA)
    rod = Rod.straight(n_elements=N_BODY, length_m=BODY_LENGTH_M, radius_m=radius, density_kg_m3=BODY_DENSITY_KG_M3,
                       youngs_modulus_pa=e, shear_modulus_pa=g, start_m=(0.0, 0.0, START_HEIGHT_M), name="body")
    area = math.pi * REFERENCE_RADIUS_M ** 2
    i1 = area ** 2 / (4.0 * math.pi)
    tail = slice(N_HEAD, N_BODY)
    s = rod.shear_stretch_stiffness_n.copy()
    s[tail] = (TAIL_SHEAR_CORRECTION * g * area, TAIL_SHEAR_CORRECTION * g * area, e * area)
    j = rod.mass_second_moment_kg_m2.copy()
    j[tail] = (BODY_DENSITY_KG_M3 * rod.rest_lengths[tail])[:, None] * np.array([i1, i1, 2.0 * i1])
    # Voronoi region v lies between elements v and v+1: those with a tail element on both sides
    # take the reference values; the head-tail region keeps the mean of the elements' own values
    b = rod.voronoi_bend_stiffness_n_m2.copy()
    b[N_HEAD:] = (e * i1, e * i1, g * 2.0 * i1)
    return rod.with_section(shear_stretch_n=s, inertia_kg_m2=j, bend_twist_n_m2=b)


def muscle_rod() -> Rod:
    """The muscle: it starts at x = 4.5 of its own lengths, 5.3 um beside the body, as in the example."""
    return Rod.straight(n_elements=N_MUSCLE, length_m=MUSCLE_LENGTH_M, radius_m=MUSCLE_RADIUS_M,
                        density_kg_m3=MUSCLE_DENSITY_KG_M3, youngs_modulus_pa=MUSCLE_YOUNGS_MODULUS_PA,
                        shear_modulus_pa=shear_modulus(MUSCLE_YOUNGS_MODULUS_PA),
                        start_m=(4.5 * MUSCLE_LENGTH_M, REFERENCE_RADIUS_M, START_HEIGHT_M), name="muscle")


def muscle_force(duration_s: float) -> Tabulated:
    """12 uN |sin(2 pi 1.8 t)| over duration_s, tabulated with its kinks on samples."""
    step = 1.0 / (2.0 * MUSCLE_FREQUENCY_HZ) / SAMPLES_PER_HALF_PERIOD
    def force(t):
        return MUSCLE_AMPLITUDE_N * np.abs(np.sin(2.0 * math.pi * MUSCLE_FREQUENCY_HZ * t))
    return Tabulated.from_function(force, duration_s + 2.0 * step, step)


def flagellum_system(duration_s: float = FINAL_TIME_S) -> System:
    """The flagellum as one System: rod 0 the body, rod 1 the muscle."""
    s = System()
    body = s.add_rod(body_rod())
    muscle = s.add_rod(muscle_rod())
    s.add_muscle(muscle, muscle_force(duration_s), cancel_elasticity=False)
    s.anchor_muscle(muscle, body, ANCHOR_ELEMENTS, stiffness_n_per_m=ANCHOR_STIFFNESS_N_PER_M, arm_m=ANCHOR_ARM_M,
                    normal=(0.0, 0.0, 1.0))
    s.add_rod_damping(muscle, MUSCLE_DAMPING_1_PER_S,
                      MUSCLE_DAMPING_1_PER_S * damper_element_mass_kg(s.rods[muscle]) * DAMPER_LENGTH_UNIT_M ** 2)
    s.add_slender_body_drag(body, VISCOSITY_PA_S, per_element_radius=True, element_velocity="mass")
    return s


def damper_element_mass_kg(rod: Rod) -> np.ndarray:
    """The element masses PyElastica's damper takes: the mean of the two nodes' masses, the end
    elements also given half of their end node's."""
    m = rod.node_mass_kg
    out = 0.5 * (m[:-1] + m[1:])
    out[0] += 0.5 * m[0]
    out[-1] += 0.5 * m[-1]
    return out


def flagellum_model(duration_s: float = FINAL_TIME_S) -> Model:
    return Model.stack(flagellum_system(duration_s))
