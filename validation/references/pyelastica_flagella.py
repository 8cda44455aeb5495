"""PyElastica 1.0 running the muscular flagellum of its own `examples/MuscularFlagella/`
(GazzolaLab/PyElastica), the reference for the `muscular-flagella` case.

Built here with PyElastica's API from the parameters and rules of that example, in its units
(mm, g, s; force in uN): the PDMS body (18 elements, 4 of them head), its tail's stiffness and
inertia reset to a 5.3 um reference radius, the 2-element muscle joined to body elements 4 and 5
by springs anchored 5.3 um off the body's centre line, the muscle's |sin| contraction, the
muscle's analytical damping and slender-body drag on the body. The two example-specific pieces
(the joint and the muscle force) are written out below as PyElastica classes; their rules are
the example's (see `docs/validation-notes.md`, "muscular-flagella"). Everything is converted to
SI only when written out.

PyElastica is a test-only dependency (the `[test]` extra); nothing in the package imports this.

Run as a script it writes the body's trajectory every `--every` seconds, flushed row by row (a
run cut short leaves every row it reached), and a JSON sidecar with the wall time, the steps
taken and the time reached, rewritten at every row::

    python -m validation.references.pyelastica_flagella --final-time 6.5 --out run.csv
"""
from __future__ import annotations

import argparse
import json
import platform
import time as _time

import numpy as np

MM = 1e-3  # m per mm

# The example's parameters, in its units (mm, g, s).
N_BODY, N_HEAD = 18, 4
BODY_LENGTH_MM = 1.927
BODY_DENSITY = 0.965e-3  # g/mm^3
E_BODY = 3.86e6  # g/(mm s^2) = Pa
POISSON = 0.5
HEAD_RADIUS_MM, TAIL_RADIUS_MM = 0.02, 0.007
REFERENCE_RADIUS_MM = 0.0053  # tail stiffness and inertia taken at this radius
N_MUSCLE = 2
MUSCLE_DENSITY = 2.6e-4  # g/mm^3
MUSCLE_RADIUS_MM = 0.01
MUSCLE_LENGTH_MM = 0.10756
E_MUSCLE = 0.3e5  # Pa
MUSCLE_DAMPING_PER_S = 1e-6 / MUSCLE_DENSITY / (np.pi * MUSCLE_RADIUS_MM ** 2)
BODY_ELEMENTS_JOINED = (4, 5)
JOINT_K = 3.8e2  # g/s^2 = 1e-3 N/m
ARM_MM = 0.0053  # the joint's anchors sit this far off the body's centre line
AMPLITUDE_UN = 12.0  # uN = g mm/s^2
FREQUENCY_HZ = 1.8
VISCOSITY = 1.2e-3  # g/(mm s) = Pa s
TIME_STEP_S = 5e-8
Z0_MM = 0.1
MID_NODE = 9  # the node PyElastica's example compares with the C++ data


def _kernels():
    from numba import njit

    @njit(cache=True)
    def joint_forces(k, normal, e0, e1, n0, n1, tangents, x_body, x_muscle, f_muscle, torque_z):
        m = 0.0
        for e, n, sign in ((e0, n0, 1.0), (e1, n1, -1.0)):
            side = np.cross(tangents[:, e], normal)
            arm = ARM_MM * side / np.linalg.norm(side)
            anchor = 0.5 * (x_body[:, e] + x_body[:, e + 1]) + arm
            f = k * (x_muscle[:, n] - anchor)
            for d in range(3):
                f_muscle[d, n] -= f[d]
            m += sign * (arm[0] * f[1] - arm[1] * f[0])  # z of arm x (f without its z)
        torque_z[0] = 0.5 * m

    @njit(cache=True)
    def joint_torques(e0, e1, mz, directors, torques):
        for d in range(3):
            torques[d, e0] += 0.5 * directors[d, 2, e0] * mz
            torques[d, e1] -= 0.5 * directors[d, 2, e1] * mz

    @njit(cache=True)
    def contraction(a, tangents, forces):
        n = tangents.shape[1]
        for e in range(n):
            for d in range(3):
                forces[d, e] += a * tangents[d, e]
                forces[d, e + 1] -= a * tangents[d, e]

    return joint_forces, joint_torques, contraction


def build(time_step_s: float = TIME_STEP_S, muscle_damping: bool = True, element_velocity: str = "mass"):
    """(simulator, body, muscle), finalized. muscle_damping=False leaves out the muscle's
    analytical damping; element_velocity="mean" gives the slender-body drag each element's plain
    mean node velocity instead of PyElastica's mass-weighted one (both only to measure how much
    those two differences from taichi-rods' model move the trajectory)."""
    import elastica as ea
    from elastica.external_forces import NoForces

    _joint_forces, _joint_torques, _contraction = _kernels()
    from elastica.joint import FreeJoint

    class Sim(ea.BaseSystemCollection, ea.Connections, ea.Forcing, ea.Damping):
        pass

    class FlagellumJoint(FreeJoint):
        """Springs from the muscle's end nodes to anchors beside body elements i and j; the muscle
        feels the spring forces, the body their in-plane moment about its centre line (averaged
        over the two anchors, half at each element, opposite signs), not the forces."""

        def __init__(self, k, normal):
            super().__init__(k, nu=0.0)
            self.normal = np.asarray(normal, float)
            self.torque_z = np.zeros(1)

        def apply_forces(self, system_one, index_one, system_two, index_two, time=0.0):
            _joint_forces(self.k, self.normal, int(index_one[0]), int(index_one[-1]), int(index_two[0]),
                          int(index_two[-1]) % system_two.position_collection.shape[1], system_one.tangents,
                          system_one.position_collection, system_two.position_collection,
                          system_two.external_forces, self.torque_z)

        def apply_torques(self, system_one, index_one, system_two, index_two, time=0.0):
            _joint_torques(int(index_one[0]), int(index_one[-1]), self.torque_z[0],
                           system_one.director_collection, system_one.external_torques)

    class Contraction(NoForces):
        """Element force amplitude |sin(2 pi f t)| along each element's tangent, to the nodes
        by the difference rule (node i gets element i's force minus element i-1's)."""

        def __init__(self, amplitude, frequency):
            super().__init__()
            self.amplitude, self.omega = float(amplitude), 2.0 * np.pi * float(frequency)

        def apply_forces(self, system, time=0.0):
            _contraction(self.amplitude * abs(np.sin(self.omega * time)), system.tangents, system.external_forces)

    sim = Sim()
    direction, normal = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    radius = np.full(N_BODY, TAIL_RADIUS_MM)
    radius[:N_HEAD] = HEAD_RADIUS_MM
    G = E_BODY / (1.0 + POISSON)
    body = ea.CosseratRod.straight_rod(N_BODY, np.array([0.0, 0.0, Z0_MM]), direction, normal, BODY_LENGTH_MM,
                                       radius, BODY_DENSITY, youngs_modulus=E_BODY, shear_modulus=G)
    # Tail elements: inertia, shear/stretch and bending at the reference radius; bending is on
    # the interior nodes, the length-weighted mean of the two elements' values.
    a_ref = np.pi * REFERENCE_RADIUS_MM ** 2
    i1 = a_ref ** 2 / (4.0 * np.pi)
    inertia = np.diag([i1, i1, 2.0 * i1])
    lengths = body.rest_lengths
    bend = np.zeros((3, N_BODY))
    for e in range(N_HEAD, N_BODY):
        body.mass_second_moment_of_inertia[..., e] = inertia * BODY_DENSITY * lengths[e]
        body.inv_mass_second_moment_of_inertia[..., e] = np.linalg.inv(body.mass_second_moment_of_inertia[..., e])
        body.shear_matrix[..., e] = np.diag([4.0 / 3.0 * G * a_ref, 4.0 / 3.0 * G * a_ref, E_BODY * a_ref])
        bend[:, e] = [E_BODY * i1, E_BODY * i1, G * 2.0 * i1]
    for v in range(N_HEAD, N_BODY - 1):  # voronoi v sits between elements v and v+1
        mean = (bend[:, v + 1] * lengths[v + 1] + bend[:, v] * lengths[v]) / (lengths[v + 1] + lengths[v])
        body.bend_matrix[..., v] = np.diag(mean)
    sim.append(body)

    muscle = ea.CosseratRod.straight_rod(N_MUSCLE, np.array([4.5 * MUSCLE_LENGTH_MM, REFERENCE_RADIUS_MM, Z0_MM]),
                                         direction, normal, MUSCLE_LENGTH_MM, MUSCLE_RADIUS_MM, MUSCLE_DENSITY,
                                         youngs_modulus=E_MUSCLE, shear_modulus=E_MUSCLE / (1.0 + POISSON))
    sim.append(muscle)
    if muscle_damping:
        sim.dampen(muscle).using(ea.AnalyticalLinearDamper, damping_constant=MUSCLE_DAMPING_PER_S,
                                 time_step=time_step_s)
    sim.connect(first_rod=body, second_rod=muscle, first_connect_idx=BODY_ELEMENTS_JOINED,
                second_connect_idx=(0, -1)).using(FlagellumJoint, k=JOINT_K, normal=normal)
    sim.add_forcing_to(muscle).using(Contraction, amplitude=AMPLITUDE_UN, frequency=FREQUENCY_HZ)
    if element_velocity == "mass":
        sim.add_forcing_to(body).using(ea.SlenderBodyTheory, dynamic_viscosity=VISCOSITY)
    else:
        sim.add_forcing_to(body).using(_mean_velocity_drag(NoForces), dynamic_viscosity=VISCOSITY)
    sim.finalize()
    return sim, body, muscle


def body_row(t_s: float, body) -> list[float]:
    """time_s, then (x, y, z) in m of: the middle node, the mass-weighted centre, the node mean."""
    x = body.position_collection
    mid = x[:, MID_NODE]
    com = (x * body.mass).sum(axis=1) / body.mass.sum()
    mean = x.mean(axis=1)
    return [float(v) for v in (t_s, *(mid * MM), *(com * MM), *(mean * MM))]


COLUMNS = ["time_s", "mid_x_m", "mid_y_m", "mid_z_m", "com_x_m", "com_y_m", "com_z_m",
           "mean_x_m", "mean_y_m", "mean_z_m"]


def _mean_velocity_drag(base):
    from numba import njit

    @njit(cache=True)
    def drag(mu, tangents, v, lengths, radius, forces):
        total = lengths.sum()
        for k in range(tangents.shape[1]):
            ve = 0.5 * (v[:, k] + v[:, k + 1])
            t = tangents[:, k]
            f = -4.0 * np.pi * mu / np.log(total / radius[k]) * lengths[k] * (ve - 0.5 * (ve @ t) * t)
            forces[:, k] += 0.5 * f
            forces[:, k + 1] += 0.5 * f

    class MeanVelocityDrag(base):
        def __init__(self, dynamic_viscosity):
            super().__init__()
            self.mu = float(dynamic_viscosity)

        def apply_forces(self, system, time=0.0):
            drag(self.mu, system.tangents, system.velocity_collection, system.lengths, system.radius,
                 system.external_forces)
    return MeanVelocityDrag


def run(final_time_s: float, every_s: float = 0.02, time_step_s: float = TIME_STEP_S, out=None, meta_path=None,
        **variant):
    """Step the example with position Verlet; returns an array with COLUMNS. With `out`, rows go
    to that CSV as they are reached, and `meta_path` gets the wall time so far at each row."""
    import elastica as ea

    sim, body, _ = build(time_step_s, **variant)
    stepper = ea.PositionVerlet()
    per_row = int(round(every_s / time_step_s))
    n_rows = int(round(final_time_s / every_s))
    rows = [body_row(0.0, body)]
    fh = open(out, "w") if out else None
    if fh:
        fh.write(",".join(COLUMNS) + "\n" + ",".join(repr(v) for v in rows[0]) + "\n")
        fh.flush()
    t, steps = 0.0, 0
    t0, c0 = _time.perf_counter(), _time.process_time()
    for _ in range(n_rows):
        for _ in range(per_row):
            t = stepper.step(sim, t, time_step_s)
        steps += per_row
        rows.append(body_row(steps * time_step_s, body))
        if fh:
            fh.write(",".join(repr(v) for v in rows[-1]) + "\n")
            fh.flush()
        if meta_path:
            _write_meta(meta_path, final_time_s, steps, time_step_s, _time.perf_counter() - t0,
                        _time.process_time() - c0)
    if fh:
        fh.close()
    return np.array(rows)


def _write_meta(path, final_time_s, steps, dt, wall_s, cpu_s):
    from importlib.metadata import version

    meta = {"program": "PyElastica", "version": version("pyelastica"),
            "example": "GazzolaLab/PyElastica examples/MuscularFlagella (rebuilt with PyElastica's API,"
                       " validation/references/pyelastica_flagella.py)",
            "integrator": "PositionVerlet", "time_step_s": dt, "final_time_s": final_time_s,
            "steps_taken": steps, "time_reached_s": steps * dt, "complete": steps * dt >= final_time_s - 1e-12,
            "wall_time_s": wall_s, "cpu_time_s": cpu_s, "wall_s_per_simulated_s": wall_s / max(steps * dt, 1e-300),
            "machine": {"processor": platform.processor() or platform.machine(), "python": platform.python_version()},
            "numba_threads": 1}
    with open(path, "w") as fh:
        json.dump(meta, fh, indent=1)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--final-time", type=float, default=6.5)
    p.add_argument("--every", type=float, default=0.02)
    p.add_argument("--out", required=True)
    a = p.parse_args(argv)
    run(a.final_time, a.every, out=a.out, meta_path=a.out.rsplit(".", 1)[0] + ".json")


if __name__ == "__main__":
    main()
