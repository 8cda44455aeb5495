"""Build the biohybrid swimmer of Fig. S2a as a System, in the reduced or the full model.

Lab frame: the scaffold lies in the x-y plane and swims head first along -x. The head is a rod
along y (its in-plane depth and thickness converted by Eqs. S3-S4) carrying the 1 mm drag sphere
of Eq. S9 at its centre node. Leg k starts at head end y = s_k w / 2 (s = +1, -1) and runs along
+x; tail k starts at that leg's tip, turned outward by the opening angle, with slender body
theory (S8) on it. A tail's held first element straddles its base (builders.cantilever_tail);
the half behind the base lies inside the leg and gets no fluid drag.

Full model: rigid joints hold legs to the head and tails to the legs; a bundle of muscle rods
(Eqs. S5-S6) spans the legs at their tips, pinned on the legs' axes, with contact (S7) between
bundle rods and between the muscle and the legs' last elements. The rest tension is
ramped in, and the legs bend under the muscle like cantilevers.

Reduced model: no legs, no muscle, no contact. Each tail base rides on a driven joint on the
head that moves it the way the leg tip moves under the muscle force F_out(t): a cantilever of
the leg's free length L and bending stiffness E I under a tip load P deflects by
P (L^3 / 3 E I + L / alpha G A) and its tip turns by P L^2 / 2 E I (swimmer.base_motion =
"heave-only" drops the turn). The tails start in the shape of the mean load (F_rest plus the
pulses' mean) and the drive adds F_out(t) minus that mean. The head rod carries the mass of the
head, legs and muscle.

Reduced model with swimmer.base_motion = "displacement" (the input of the paper's Sp analysis,
Figs. S4 and S10: "two tails actuated cyclically at their base with a displacement amplitude of
20 um"): each tail base starts at the unloaded leg tip and is displaced relative to the head by
swimmer.drive_amplitude_m times a unit sine or triangle at the contraction frequency, in the
plane and across the tail, the two tails mirrored (both inward at once); the base's angle is
held to the head. No muscle force enters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import geometry
from ..model.builders import cantilever_tail
from ..model.rod import SHEAR_CORRECTION, Rod
from .design import SwimmerDesign
from ..model.system import System
from ..model.waveforms import GaussianPulseTrain, Sine, Triangle, Waveform

Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class LegCompliance:
    """Tip response of one leg to a tip load P: deflection delta = P * deflection_m_per_n,
    tip rotation theta = P * rotation_rad_per_n (Euler-Bernoulli plus shear)."""

    deflection_m_per_n: float
    rotation_rad_per_n: float


def leg_compliance(d: SwimmerDesign) -> LegCompliance:
    """Closed-form cantilever compliance of a leg (the reduced model's leg)."""
    radius, e_rod = geometry.rectangular_beam_to_rod(d.legs_width_m, d.legs_thickness_m, d.material_pdms_youngs_modulus_pa)
    ei = geometry.beam_bending_stiffness(d.legs_width_m, d.legs_thickness_m, d.material_pdms_youngs_modulus_pa)
    shear = SHEAR_CORRECTION * e_rod / 3.0 * math.pi * radius**2  # alpha G A at Poisson ratio 1/2
    length = d.legs_length_m
    return LegCompliance(length**3 / (3.0 * ei) + length / shear, length**2 / (2.0 * ei))


def base_turn_rad_per_n(d: SwimmerDesign) -> float:
    """Reduced model: tail-base turn per newton of F_out, the leg tip's (0 for base_motion
    "heave-only")."""
    return leg_compliance(d).rotation_rad_per_n if d.swimmer_base_motion == "leg-tip" else 0.0


def mean_pulse_force_n(d: SwimmerDesign) -> float:
    """Time mean of Eq. S6's pulse train, F_peak f sqrt(pi / C) (N)."""
    return d.muscle_peak_force_n * math.sqrt(math.pi / d.muscle_width_constant_1_per_s2) * d.muscle_frequency_hz


def muscle_force(d: SwimmerDesign) -> GaussianPulseTrain:
    """F_out(t) of Eq. S6 in N, the rest tension ramped in over muscle.ramp_s."""
    return GaussianPulseTrain(rest=d.muscle_rest_force_n, peak=d.muscle_peak_force_n,
                              frequency_hz=d.muscle_frequency_hz, width_constant_1_per_s2=d.muscle_width_constant_1_per_s2,
                              ramp_s=d.muscle_ramp_s)


@dataclass
class SwimmerLayout:
    """Where things are in the built system (rod indices; node indices are per rod)."""

    head: int
    head_centre_node: int
    legs: list[int]
    tails: list[int]
    muscles: list[int]
    sides: list[int]  # +1 / -1: the side (sign of y) of each tail's leg


def _sides(d: SwimmerDesign) -> list[int]:
    return [1, -1][: d.swimmer_tail_count]


def _tail_direction(d: SwimmerDesign, side: int, extra_turn_rad: float = 0.0) -> np.ndarray:
    """Tail direction: +x turned outward (towards +side y) by the opening angle, then inward by extra_turn."""
    a = math.radians(d.tail_opening_angle_deg) - extra_turn_rad
    return np.array([math.cos(a), side * math.sin(a), 0.0])


def _head(d: SwimmerDesign, mass_kg: float | None = None) -> Rod:
    radius, e_rod = geometry.rectangular_beam_to_rod(d.head_thickness_m, d.head_depth_m, d.material_pdms_youngs_modulus_pa)
    density = d.material_pdms_density_kg_m3
    if mass_kg is not None:
        density = mass_kg / (math.pi * radius**2 * d.head_width_m)
    return Rod.straight(n_elements=d.head_elements, length_m=d.head_width_m, radius_m=radius, density_kg_m3=density,
                        youngs_modulus_pa=e_rod, start_m=(0.0, -0.5 * d.head_width_m, 0.0), direction=(0.0, 1.0, 0.0),
                        normal=(1.0, 0.0, 0.0), name="head")


def _add_tail(s: System, d: SwimmerDesign, base, direction, k: int) -> int:
    """Tail k as a rod from base along direction, with slender body drag (S8) on its free part."""
    tail = s.add_rod(_tail(d, base, direction, k))
    s.add_slender_body_drag(tail, d.fluid_viscosity_pa_s, length_m=d.tail_length_m, held_first_element=True)
    return tail


def _tail(d: SwimmerDesign, base, direction, k: int) -> Rod:
    normal = np.cross(Z, direction)
    return cantilever_tail(length_m=d.tail_length_m, width_m=d.tail_width_m, thickness_m=d.tail_thickness_m,
                           n_elements=d.tail_elements, youngs_modulus_pa=d.material_pdms_youngs_modulus_pa,
                           density_kg_m3=d.material_pdms_density_kg_m3, base_m=base, direction=direction,
                           normal=normal, name=f"tail{k}")


def _leg(d: SwimmerDesign, side: int) -> Rod:
    return cantilever_tail(length_m=d.legs_length_m, width_m=d.legs_width_m, thickness_m=d.legs_thickness_m,
                           n_elements=d.legs_elements, youngs_modulus_pa=d.material_pdms_youngs_modulus_pa,
                           density_kg_m3=d.material_pdms_density_kg_m3, base_m=(0.0, side * 0.5 * d.head_width_m, 0.0),
                           direction=(1.0, 0.0, 0.0), normal=(0.0, 1.0, 0.0), name=f"leg{0 if side > 0 else 1}")


def muscle_radius_m(d: SwimmerDesign) -> float:
    """Radius of one bundle rod: the bundle's cross-section A0 split equally."""
    return math.sqrt(d.muscle_cross_section_m2 / (d.muscle_rods * math.pi))


def _muscle_rods(d: SwimmerDesign) -> list[Rod]:
    """Bundle rods from leg tip to leg tip, side by side out of the plane (z), touching."""
    r = muscle_radius_m(d)
    rods = []
    for k in range(d.muscle_rods):
        z = (k - 0.5 * (d.muscle_rods - 1)) * 2.0 * r
        rods.append(Rod.straight(n_elements=d.muscle_elements, length_m=d.head_width_m, radius_m=r,
                                 density_kg_m3=d.muscle_density_kg_m3, youngs_modulus_pa=d.muscle_youngs_modulus_pa,
                                 start_m=(d.legs_length_m, 0.5 * d.head_width_m, z), direction=(0.0, -1.0, 0.0),
                                 normal=(1.0, 0.0, 0.0), name=f"muscle{k}"))
    return rods


def _head_end(side: int) -> int:
    return -1 if side > 0 else 0


def build_full(d: SwimmerDesign) -> tuple[System, SwimmerLayout]:
    """The full model: head, legs, tails, muscle bundle, joints and contact."""
    s = System()
    mu = d.fluid_viscosity_pa_s
    head = s.add_rod(_head(d))
    centre = d.head_elements // 2
    s.add_stokes_sphere(head, centre, 0.5 * d.head_sphere_diameter_m, mu)
    legs, tails = [], []
    for side in (1, -1):
        leg = s.add_rod(_leg(d, side))
        s.add_joint(head, _head_end(side), leg, 0)
        legs.append(leg)
    for k, side in enumerate(_sides(d)):
        leg_rod = s.rods[legs[k]]
        tail = _add_tail(s, d, leg_rod.positions[-1], _tail_direction(d, side), k)
        s.add_joint(legs[k], -1, tail, 0)
        tails.append(tail)
    leg_radius = float(s.rods[legs[0]].radius_m[0])
    force = muscle_force(d)
    muscles = []
    near_tip = (max(d.legs_elements - 3, 0), d.legs_elements)
    for rod in _muscle_rods(d):
        m = s.add_rod(rod)
        # pinned on the leg axis at the tip (offset only out of the plane), so the muscle's pull
        # is a tip load through the leg's axis; its elements that reach into the legs at the pins
        # (within r_leg + r_muscle of an end) are left out of the contact with the legs
        s.add_joint(legs[0], -1, m, 0, rigid=False)
        s.add_joint(legs[1], -1, m, -1, rigid=False)
        s.add_muscle(m, force, share=1.0 / d.muscle_rods)
        skip = int(math.ceil((leg_radius + rod.radius_m[0]) / rod.rest_lengths[0]))
        if d.muscle_elements - 2 * skip > 0:
            for leg in legs:
                s.add_contact(m, leg, elements_a=(skip, d.muscle_elements - skip), elements_b=near_tip,
                              stiffness_kg_per_s2=d.contact_stiffness_kg_per_s2, damping_kg_per_s=d.contact_damping_kg_per_s)
        muscles.append(m)
    for a, b in zip(muscles, muscles[1:]):
        s.add_contact(a, b, stiffness_kg_per_s2=d.contact_stiffness_kg_per_s2, damping_kg_per_s=d.contact_damping_kg_per_s)
    return s, SwimmerLayout(head, centre, legs, tails, muscles, _sides(d))


def displacement_drive(d: SwimmerDesign) -> Waveform:
    """The prescribed base displacement (m) of base_motion "displacement": positive is inward."""
    shape = Sine if d.swimmer_drive_waveform == "sine" else Triangle
    return shape(amplitude=d.swimmer_drive_amplitude_m, frequency_hz=d.muscle_frequency_hz)


def _inward_across_tail(direction: np.ndarray, side: int) -> np.ndarray:
    """Unit vector in the plane, perpendicular to the tail, pointing towards the swimming axis."""
    return -side * np.cross(Z, direction)


def _legs_and_muscle_mass(d: SwimmerDesign) -> float:
    radius, _ = geometry.rectangular_beam_to_rod(d.legs_width_m, d.legs_thickness_m, d.material_pdms_youngs_modulus_pa)
    legs = 2.0 * d.material_pdms_density_kg_m3 * math.pi * radius**2 * d.legs_length_m
    muscle = d.muscle_density_kg_m3 * d.muscle_cross_section_m2 * d.head_width_m
    return legs + muscle


def build_reduced(d: SwimmerDesign) -> tuple[System, SwimmerLayout]:
    """The reduced model: head and tails, tail bases driven like the leg tips."""
    s = System()
    mu = d.fluid_viscosity_pa_s
    plain = _head(d)
    head_mass = float(plain.element_mass_kg.sum()) + _legs_and_muscle_mass(d)
    head = s.add_rod(_head(d, mass_kg=head_mass))
    centre = d.head_elements // 2
    s.add_stokes_sphere(head, centre, 0.5 * d.head_sphere_diameter_m, mu)
    if d.swimmer_base_motion == "displacement":
        tails = [_displaced_tail(s, d, head, k, side) for k, side in enumerate(_sides(d))]
        return s, SwimmerLayout(head, centre, [], tails, [], _sides(d))
    c = leg_compliance(d)
    turn_per_n = base_turn_rad_per_n(d)
    # start in the shape of the mean load (rest tension plus the pulses' mean), so that long tails,
    # whose slowest mode relaxes in zeta L^4 / E I (seconds at Sp ~ 4), need not drift to it
    mean_active = mean_pulse_force_n(d)
    mean_load = d.muscle_rest_force_n + mean_active
    rest_deflection = c.deflection_m_per_n * mean_load
    rest_turn = turn_per_n * mean_load
    drive = GaussianPulseTrain(rest=-mean_active, peak=d.muscle_peak_force_n, frequency_hz=d.muscle_frequency_hz,
                               width_constant_1_per_s2=d.muscle_width_constant_1_per_s2)
    tails = []
    for k, side in enumerate(_sides(d)):
        inward = np.array([0.0, -side, 0.0])
        tip = np.array([d.legs_length_m, side * 0.5 * d.head_width_m, 0.0]) + rest_deflection * inward
        direction = _tail_direction(d, side, extra_turn_rad=rest_turn)
        tail = _add_tail(s, d, tip, direction, k)
        rod = s.rods[tail]
        # per newton of F_out: the tip moves inward and turns inward (about -side z); the held
        # first element straddles the tip, so its node 0 (l0/2 behind the tip) swings with the turn
        turn_axis = -side * Z
        behind = rod.positions[0] - tip
        offset_per_n = c.deflection_m_per_n * inward + turn_per_n * np.cross(turn_axis, behind)
        s.add_joint(head, _head_end(side), tail, 0, drive=drive, drive_offset_m=offset_per_n,
                    drive_rotation_rad=turn_per_n * turn_axis)
        tails.append(tail)
    return s, SwimmerLayout(head, centre, [], tails, [], _sides(d))


def _displaced_tail(s: System, d: SwimmerDesign, head: int, k: int, side: int) -> int:
    """Tail k rooted at the unloaded leg tip, its held first element translated by the
    displacement drive across the tail (no turn)."""
    tip = np.array([d.legs_length_m, side * 0.5 * d.head_width_m, 0.0])
    direction = _tail_direction(d, side)
    tail = _add_tail(s, d, tip, direction, k)
    s.add_joint(head, _head_end(side), tail, 0, drive=displacement_drive(d),
                drive_offset_m=_inward_across_tail(direction, side))
    return tail


def build(d: SwimmerDesign) -> tuple[System, SwimmerLayout]:
    """The design's model (swimmer.model: 'reduced' or 'full')."""
    return build_full(d) if d.swimmer_model == "full" else build_reduced(d)
