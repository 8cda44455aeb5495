"""Time to the answer: one observable at one accuracy, by each integrator and by PyElastica.

The observable is Table S3 case 1's tip amplitude over the last of 4 drive periods: the 1 mm
tail in the FEA cases' fluid (S8), its base driven by a 20 um, 1.25 Hz triangle wave, at the
paper's 50 elements. The converged value is the implicit integrator's at 8 times the table-s3
case's step (IMPLICIT_STEPS_PER_PERIOD). Each row is one run from a built model to the answer
(kernels already compiled), with its value and its difference from the converged one:
- taichi_rods with Verlet at 0.9 x its stable step estimate;
- taichi_rods with the implicit integrator at each step of LADDER (steps per period). Its answer
  is the coarsest of them within ACCURACY of the converged value (`answer: true`): the step a
  user would take for that accuracy;
- PyElastica 1.0 at the same stable step, on the same rod (its own slender body theory), its
  base driven by a constraint that prescribes the same triangle wave.

The bars compare the implicit answer's wall time with PyElastica's and with Verlet's.

    python -m taichi_rods_benchmarks.time_to_answer --out benchmarks/time-to-answer.json
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

WORKLOAD = "time_to_answer_table_s3_case1"
PERIODS = 4
N_ELEMENTS = 50
IMPLICIT_STEPS_PER_PERIOD = 400  # the table-s3 case's implicit step
LADDER = (25, 50, 100, 200, IMPLICIT_STEPS_PER_PERIOD)  # implicit steps per period tried
CONVERGED_FACTOR = 8
ACCURACY = 1e-3        # within 0.1% of the converged value
SPEEDUP_BAR = 100.0    # the implicit integrator against PyElastica


def case1_model():
    """Table S3 case 1 alone, as the table-s3 case builds it."""
    from taichi_rods.model.system import Model
    from taichi_rods_validation import table_s3
    from taichi_rods_validation.common import Tail
    from taichi_rods_validation.paper import paper_value

    tail = Tail(length_m=1.0e-3)
    mu, f = paper_value("viscosity_fea_cases"), paper_value("case_frequency")
    return Model.stack(table_s3._systems(tail, {"n_elements": N_ELEMENTS}, mu, f)[0]), tail, mu, f


def last_period_amplitude(times_s: np.ndarray, tip_z_m: np.ndarray, f: float) -> float:
    last = times_s >= times_s[-1] - 1.0 / f - 1e-12
    return 0.5 * float(np.ptp(tip_z_m[last]))


def ours(integrator: str, steps_per_period: int | None = None) -> dict:
    """One taichi_rods run of case 1 to its answer: value (m) and wall time (s)."""
    from taichi_rods.solver.simulator import Simulator
    from taichi_rods.solver.stability import stable_dt

    model, _, _, f = case1_model()
    dt = 0.9 * stable_dt(model) if integrator == "verlet" else 1.0 / (steps_per_period * f)
    every = max(1, int(round(1.0 / (400.0 * f * dt))))
    t0 = time.perf_counter()
    sim = Simulator(model, dt, integrator=integrator)
    rec = sim.run(duration_s=PERIODS / f, record_every=every)
    wall = time.perf_counter() - t0
    return {"workload": WORKLOAD, "code": "taichi_rods", "integrator": integrator, "dt_s": dt,
            "steps_per_period": steps_per_period, "steps": int(sim.state.step), "wall_s": wall,
            "value": last_period_amplitude(rec.times_s, rec.positions_m[0, :, -1, 2], f),
            **({k: v for k, v in sim.integrator_summary().items() if k != "integrator"})}


def pyelastica() -> dict:
    """The same case in PyElastica 1.0 (mm/g/s inside), at our stable step estimate of the rod."""
    import elastica as ea

    from taichi_rods.model import geometry
    from taichi_rods.model.waveforms import Triangle
    from taichi_rods.solver.stability import stable_dt
    from taichi_rods_validation.paper import paper_value

    model, tail, mu, f = case1_model()
    dt = 0.9 * stable_dt(model)
    mm = 1e3
    x = model.positions[0] * mm
    n = N_ELEMENTS
    radius, e_rod = geometry.rectangular_beam_to_rod(tail.width_m, tail.thickness_m, tail.youngs_modulus_pa)
    amplitude = paper_value("case1_base_amplitude") * mm
    drive = Triangle(amplitude, f)  # (the same wave in scalar arithmetic below; checked against it here)

    def triangle(time: float) -> tuple[float, float]:
        """The drive's value and rate at time, as a PyElastica user writes a boundary condition:
        plain scalar arithmetic, no array per call (a corner: the mean of its sides, 0)."""
        u = (f * time) % 1.0
        if u < 0.25:
            return amplitude * 4.0 * u, amplitude * 4.0 * f
        if u < 0.75:
            return amplitude * (2.0 - 4.0 * u), -amplitude * 4.0 * f if u > 0.25 else 0.0
        return amplitude * (4.0 * u - 4.0), amplitude * 4.0 * f if u > 0.75 else 0.0

    for t_check in np.linspace(0.013, 3.0, 37):
        value, rate = triangle(float(t_check))
        assert abs(value - float(drive(t_check))) <= 1e-12 * amplitude
        assert abs(rate - (float(drive(t_check + 1e-7)) - float(drive(t_check - 1e-7))) / 2e-7) <= 1e-6 * amplitude * f

    class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
        pass

    class TriangleBase(ea.ConstraintBase):
        """Node 0 at its start plus the triangle wave along z, element 0's directors held."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.x0 = x[0].copy()
            self.q0 = None

        def constrain_values(self, system, time):
            rod = system
            if self.q0 is None:
                self.q0 = rod.director_collection[..., 0].copy()
            rod.position_collection[0, 0] = self.x0[0]
            rod.position_collection[1, 0] = self.x0[1]
            rod.position_collection[2, 0] = self.x0[2] + triangle(float(time))[0]
            rod.director_collection[..., 0] = self.q0

        def constrain_rates(self, system, time):
            rod = system
            rod.velocity_collection[0, 0] = 0.0
            rod.velocity_collection[1, 0] = 0.0
            rod.velocity_collection[2, 0] = triangle(float(time))[1]
            rod.omega_collection[:, 0] = 0.0

    t0 = time.perf_counter()
    sim = Sim()
    length = float(np.linalg.norm(x[-1] - x[0]))
    rod = ea.CosseratRod.straight_rod(n, x[0], np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), length,
                                      radius * mm, tail.density_kg_m3 * 1e-6, youngs_modulus=e_rod,
                                      shear_modulus=e_rod / 3.0)
    sim.append(rod)
    sim.constrain(rod).using(TriangleBase, constrained_position_idx=(0,), constrained_director_idx=(0,))
    sim.add_forcing_to(rod).using(ea.SlenderBodyTheory, dynamic_viscosity=mu)
    sim.finalize()
    stepper = ea.PositionVerlet()
    steps = int(round(PERIODS / (f * dt)))
    every = max(1, int(round(1.0 / (400.0 * f * dt))))
    t = np.float64(0.0)
    times, tips = [], []
    for s in range(steps):
        t = stepper.step(sim, t, np.float64(dt))
        if (s + 1) % every == 0:
            times.append(float(t))
            tips.append(rod.position_collection[2, -1] / mm)
    wall = time.perf_counter() - t0
    return {"workload": WORKLOAD, "code": "pyelastica", "integrator": "verlet", "dt_s": dt,
            "steps_per_period": None, "steps": steps,
            "wall_s": wall, "value": last_period_amplitude(np.array(times), np.array(tips), f)}


def mark_answers(rows: list[dict], converged: float) -> dict:
    """Give each row its difference from the converged value, whether that is within ACCURACY,
    and whether it is its code's answer: every Verlet row, and of the implicit rows (coarsest
    first) the first within ACCURACY, else the finest. Returns the implicit answer."""
    for r in rows:
        r["relative_difference_from_converged"] = r["value"] / converged - 1.0
        r["within_accuracy"] = bool(abs(r["relative_difference_from_converged"]) <= ACCURACY)
        r["answer"] = r["integrator"] != "implicit"
    implicit = [r for r in rows if r["integrator"] == "implicit"]
    answer = next((r for r in implicit if r["within_accuracy"]), implicit[-1])
    answer["answer"] = True
    return answer


def measure(with_pyelastica: bool = True) -> dict:
    """Every row, side by side in one run, and the bars."""
    ours("implicit", 50)  # compile (or load) the kernels first: the rows time the runs, not the compilers
    ours("verlet")
    converged = ours("implicit", CONVERGED_FACTOR * IMPLICIT_STEPS_PER_PERIOD)["value"]
    rows = [ours("verlet")] + [ours("implicit", n) for n in LADDER]
    if with_pyelastica:
        rows.append(pyelastica())
    answer = mark_answers(rows, converged)
    wall = {(r["code"], r["integrator"]): r["wall_s"] for r in rows if r["answer"]}
    implicit = wall[("taichi_rods", "implicit")] if answer["within_accuracy"] else float("inf")
    bars = [{"bar": f"time to the answer: implicit >= {SPEEDUP_BAR:g}x faster than PyElastica at its stable step",
             "required_ratio": SPEEDUP_BAR,
             "measured_ratio": None if ("pyelastica", "verlet") not in wall else wall[("pyelastica", "verlet")] / implicit,
             "pass": None if ("pyelastica", "verlet") not in wall
             else bool(wall[("pyelastica", "verlet")] / implicit >= SPEEDUP_BAR)},
            {"bar": "time to the answer: implicit faster than Verlet",
             "required_ratio": 1.0, "measured_ratio": wall[("taichi_rods", "verlet")] / implicit,
             "pass": bool(wall[("taichi_rods", "verlet")] / implicit >= 1.0)}]
    return {"observable": "Table S3 case 1 tip amplitude over the last of 4 periods (m)",
            "converged_value": converged, "converged_by": f"implicit, {CONVERGED_FACTOR * IMPLICIT_STEPS_PER_PERIOD} "
            "steps per period", "accuracy": ACCURACY, "rows": rows, "bars": bars}


def main(argv: list[str] | None = None) -> int:
    from taichi_rods import runtime
    from taichi_rods.runtime import provenance

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("time-to-answer.json"))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--no-pyelastica", action="store_true")
    args = parser.parse_args(argv)
    runtime.init("cpu", args.threads)
    data = measure(not args.no_pyelastica)
    data["machine"] = provenance.collect(threads=args.threads)
    from taichi_rods.io.atomic import write_atomic
    write_atomic(args.out, lambda fh: fh.write(json.dumps(data, indent=2).encode()))
    for r in data["rows"]:
        print(f"{r['code']:12s} {r['integrator']:9s} dt {r['dt_s']:.3g} s  wall {r['wall_s']:8.2f} s  "
              f"value {r['value']:.6e} m  ({r['relative_difference_from_converged']:+.3%})"
              f"{'  <- answer' if r['answer'] else ''}")
    for b in data["bars"]:
        print(b["bar"], b["measured_ratio"], b["pass"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
