"""The benchmark workloads, built identically in taichi_rods (SI) and PyElastica (mm/g/s).

Every workload is the paper's PDMS tail (a 10 um x 100 um rectangular beam, E = 1.7 MPa,
density 965 kg/m^3, 1 mm long) converted to a round rod by Eqs. S3-S4, clamped at node 0
(position and the first element's directors held), with a small tip force ramped linearly from
0 to TIP_FORCE_N over RAMP_S so that the rod actually deflects. Workload 2 adds slender body
theory (S8) in a 0.6 mPa s fluid.

PyElastica 1.0.0 rejects these inputs in SI (its bend matrix, ~1e-14 N m^2, is below its
absolute tolerance), so its rods are built in mm/g/s: lengths in mm, masses in g, time in s.
Then 1 Pa = 1 g/(mm s^2) and 1 Pa s = 1 g/(mm s) numerically, a density of 965 kg/m^3 is
9.65e-4 g/mm^3 and a force of 1 N is 1e6 g mm/s^2. Positions are converted back to metres
before any comparison.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from taichi_rods.model import geometry
from taichi_rods.paper import values as paper_values
from taichi_rods.errors import InputError
from taichi_rods.model.rod import Rod
from taichi_rods.solver.stability import stable_time_step
from taichi_rods.model.system import Model, System
from taichi_rods.model.waveforms import Tabulated

# -- the paper's tail (SI; the paper's numbers from taichi_rods/paper/paper_values.toml) ---------------
WIDTH_M = paper_values.value("inputs.tail_width")
THICKNESS_M = paper_values.value("inputs.tail_thickness")
E_PDMS_PA = paper_values.value("inputs.pdms_youngs_modulus")
DENSITY_KG_M3 = paper_values.value("inputs.pdms_density")
LENGTH_M = 1e-3
VISCOSITY_PA_S = paper_values.value("inputs.viscosity_fea_cases")   # the FEA cases' fluid (Table S3)
POISSON = 0.5                       # both codes: G = E / (2 (1 + nu)) = E / 3
RADIUS_M, E_ROD_PA = geometry.rectangular_beam_to_rod(WIDTH_M, THICKNESS_M, E_PDMS_PA)
SHEAR_MODULUS_PA = E_ROD_PA / (2.0 * (1.0 + POISSON))

DIRECTION = np.array([1.0, 0.0, 0.0])
NORMAL = np.array([0.0, 0.0, 1.0])
FORCE_DIRECTION = np.array([0.0, 1.0, 0.0])
TIP_FORCE_N = 2e-9                  # ramped 0 -> TIP_FORCE_N over RAMP_S, then held
RAMP_S = 1e-3

PAPER_DT_S = paper_values.value("inputs.time_step")             # the paper's time step
PAPER_DURATION_S = paper_values.value("inputs.total_time")      # the paper's swimmer run
PAPER_STEPS = int(round(PAPER_DURATION_S / PAPER_DT_S))   # 3.5e8
DT_SAFETY = 0.9                     # dt = min(paper dt, 0.9 x stable estimate of the finest rod)

# -- mm/g/s for PyElastica ----------------------------------------------------------------------
MM_PER_M = 1e3
G_MM3_PER_KG_M3 = 1e-6              # 1 kg/m^3 = 1e-6 g/mm^3
FORCE_MMGS_PER_N = 1e6              # 1 N = 1e6 g mm/s^2


@dataclass(frozen=True)
class Workload:
    """One measured case. `workload` is the family name written to the JSON rows."""

    workload: str
    n_elements: int
    batch: int
    dt_s: float
    viscosity_pa_s: float | None = None
    fixed_steps: bool = False       # both codes take the same steps (needed for the agreement)
    swimmer_model: str | None = None  # workloads 5 and 6: "reduced" or "full" two-tail swimmer
    kernel: str | None = None         # "lanes" or "per system" to ask for one (workload 6); None: the Simulator's choice

    @property
    def element_count(self) -> int:
        """Elements advanced per step, batch counted."""
        return self.n_elements * self.batch

    @property
    def label(self) -> str:
        if self.swimmer_model:
            kernel = f", {self.kernel} kernel" if self.kernel else ""
            return f"{self.workload} ({self.batch} x {self.swimmer_model} model, {self.n_elements} el{kernel})"
        fluid = " + SBT" if self.viscosity_pa_s else ""
        return f"{self.workload} ({self.n_elements} el x {self.batch}{fluid})"


# -- taichi_rods --------------------------------------------------------------------------------
def tail_rod(n_elements: int) -> Rod:
    return Rod.straight(n_elements=n_elements, length_m=LENGTH_M, radius_m=RADIUS_M, density_kg_m3=DENSITY_KG_M3,
                        youngs_modulus_pa=E_ROD_PA, shear_modulus_pa=SHEAR_MODULUS_PA, direction=DIRECTION,
                        normal=NORMAL, name="tail")


def tail_system(n_elements: int, viscosity_pa_s: float | None = None) -> System:
    s = System()
    i = s.add_rod(tail_rod(n_elements))
    s.clamp(i, 0)
    if viscosity_pa_s:
        s.add_slender_body_drag(i, viscosity_pa_s)
    s.add_point_force(i, -1, FORCE_DIRECTION, Tabulated(0.0, RAMP_S, (0.0, TIP_FORCE_N)))
    return s


def swimmer_design(model: str):
    """The paper's two-tail swimmer with 50-element tails (the workload-1 tail) and the Table S2
    muscle (25 elements)."""
    from taichi_rods.swimmer.design import SwimmerDesign

    return SwimmerDesign(swimmer_model=model, tail_elements=50)


def taichi_model(w: Workload) -> Model:
    if w.workload == FLAGELLUM:
        from taichi_rods_validation.flagellum_model import flagellum_model

        return flagellum_model()
    if w.swimmer_model:
        from taichi_rods.swimmer.build import build

        return Model.stack([build(swimmer_design(w.swimmer_model))[0] for _ in range(w.batch)])
    # one system stacked B times: the tails are identical, and building thousands takes minutes
    return Model.stack([tail_system(w.n_elements, w.viscosity_pa_s)] * w.batch)


def swimmer_workload(model: str, workload: str = None, batch: int = 1, kernel: str | None = None) -> Workload:
    m = taichi_model(Workload(SWIMMER, 0, 1, 1.0, swimmer_model=model))
    dt = min(PAPER_DT_S, DT_SAFETY * float(np.min(stable_time_step(m))))
    return Workload(workload or SWIMMER, m.n_elements, batch, dt, swimmer_model=model, kernel=kernel)


def stable_dt_s(n_elements: int, viscosity_pa_s: float | None = None) -> float:
    """taichi_rods' stable time step estimate for one tail (pure NumPy, no Taichi needed)."""
    return float(np.min(stable_time_step(Model.stack(tail_system(n_elements, viscosity_pa_s)))))


def workload_dt_s(finest_n_elements: int, viscosity_pa_s: float | None = None) -> float:
    """The paper's dt where it is stable, else 0.9 x the stable estimate of the workload's finest rod."""
    return min(PAPER_DT_S, DT_SAFETY * stable_dt_s(finest_n_elements, viscosity_pa_s))


def tip_rest_position_m() -> np.ndarray:
    return LENGTH_M * DIRECTION


# -- the workload list --------------------------------------------------------------------------
SINGLE_TAIL = "1_single_tail"
SINGLE_TAIL_SBT = "2_single_tail_sbt"
BATCH = "3_batch_of_tails"
RESOLUTION = "4_rod_resolution"
SWIMMER = "5_two_tail_swimmer"
FULL_SWIMMER_BATCH = "6_full_swimmer_batch"  # 8 full swimmers in each kernel: what the lanes give muscles and contact
FULL_SWIMMER_BATCH_SIZE = 8
FLAGELLUM = "7_muscular_flagella"  # PyElastica's own example (validation case muscular-flagella), at its step
KERNELS = ("lanes", "per system")

FULL_BATCHES = (2, 16, 64, 256)
FULL_RESOLUTIONS = (25, 50, 100, 200, 1000)
QUICK_BATCHES = (2,)
QUICK_RESOLUTIONS = (25,)

SWIMMER_SKIP_REASON = ("PyElastica: the two-tail swimmer is timed for taichi_rods only; building the same "
                       "scaffold, muscle (S5) and driven joints in PyElastica is not part of this benchmark")


def flagellum_workload() -> Workload:
    """PyElastica's muscular flagellum (body 18 elements, muscle 2), both codes at the example's 5e-8 s."""
    from taichi_rods_validation import flagellum_model as F

    return Workload(FLAGELLUM, F.N_BODY + F.N_MUSCLE, 1, F.PEER_TIME_STEP_S)


def selected(batches=(), rod_elements=()) -> list[Workload]:
    """Only workload 3 at these batch sizes and workload 4 at these element counts (the rods at the
    same time step as in the full list, that of its finest rod, so the rows compare)."""
    for name, values in (("batch", batches), ("rod_elements", rod_elements)):
        if any(not isinstance(v, int) or v < 1 for v in values):
            raise InputError(f"{name}: got {list(values)}; allowed: integers >= 1")
    dt_res = workload_dt_s(max((*FULL_RESOLUTIONS, *rod_elements)))
    return ([Workload(BATCH, 50, b, workload_dt_s(50)) for b in batches]
            + [Workload(RESOLUTION, n, 1, dt_res) for n in rod_elements])


def workloads(quick: bool) -> list[Workload]:
    """Workloads 1-5 in the order they are measured (workload 5, the swimmer: taichi_rods only)."""
    dt50 = workload_dt_s(50)
    batches = QUICK_BATCHES if quick else FULL_BATCHES
    sizes = QUICK_RESOLUTIONS if quick else FULL_RESOLUTIONS
    dt_res = workload_dt_s(max(sizes))
    out = [Workload(SINGLE_TAIL, 50, 1, dt50, fixed_steps=True),
           Workload(SINGLE_TAIL_SBT, 50, 1, workload_dt_s(50, VISCOSITY_PA_S), VISCOSITY_PA_S, fixed_steps=True)]
    out += [Workload(BATCH, 50, b, dt50) for b in batches]
    out += [Workload(RESOLUTION, n, 1, dt_res) for n in sizes]
    out += [swimmer_workload("reduced")] + ([] if quick else [swimmer_workload("full")])
    if not quick:
        out += [swimmer_workload("full", FULL_SWIMMER_BATCH, FULL_SWIMMER_BATCH_SIZE, k) for k in KERNELS]
    out.append(flagellum_workload())
    return out


def skipped(quick: bool) -> list[dict]:
    out = [{"workload": w, "code": "pyelastica", "reason": SWIMMER_SKIP_REASON} for w in (SWIMMER, FULL_SWIMMER_BATCH)]
    if quick:
        out.append({"workload": BATCH, "code": "both", "reason": f"quick mode: batches {list(FULL_BATCHES)} "
                    f"reduced to {list(QUICK_BATCHES)}"})
        out.append({"workload": RESOLUTION, "code": "both", "reason": f"quick mode: element counts "
                    f"{list(FULL_RESOLUTIONS)} reduced to {list(QUICK_RESOLUTIONS)}"})
    return out


# -- PyElastica ---------------------------------------------------------------------------------
class PyElasticaRun:
    """The same workload as a PyElastica 1.0.0 simulator (mm/g/s), all rods in one collection.

    `step(n)` advances n position-Verlet steps through PyElastica's own stepper; `tip_m()` gives
    rod 0's last node in metres.
    """

    def __init__(self, w: Workload):
        import elastica as ea

        class _Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing):
            pass

        t0 = time.perf_counter()
        self.workload = w
        self.sim = _Sim()
        self.rods = []
        force = TIP_FORCE_N * FORCE_MMGS_PER_N * FORCE_DIRECTION
        for _ in range(w.batch):
            rod = ea.CosseratRod.straight_rod(
                w.n_elements, np.zeros(3), DIRECTION.copy(), NORMAL.copy(), LENGTH_M * MM_PER_M,
                RADIUS_M * MM_PER_M, DENSITY_KG_M3 * G_MM3_PER_KG_M3, youngs_modulus=E_ROD_PA,
                shear_modulus=SHEAR_MODULUS_PA)
            self.sim.append(rod)
            self.sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                                          constrained_director_idx=(0,))
            self.sim.add_forcing_to(rod).using(ea.EndpointForces, np.zeros(3), force, ramp_up_time=RAMP_S)
            if w.viscosity_pa_s:
                self.sim.add_forcing_to(rod).using(ea.SlenderBodyTheory, dynamic_viscosity=w.viscosity_pa_s)
            self.rods.append(rod)
        self.sim.finalize()
        self.stepper = ea.PositionVerlet()
        self.time = np.float64(0.0)
        self.dt = np.float64(w.dt_s)
        self.build_s = time.perf_counter() - t0

    def step(self, n_steps: int) -> None:
        stepper, sim, t, dt = self.stepper, self.sim, self.time, self.dt
        for _ in range(n_steps):
            t = stepper.step(sim, t, dt)
        self.time = t

    def tip_m(self, rod: int = 0) -> np.ndarray:
        return self.rods[rod].position_collection[:, -1].copy() / MM_PER_M


class PyElasticaFlagellum:
    """PyElastica 1.0 stepping its own muscular flagellum example (mm/g/s), as built in
    validation/references/pyelastica_flagella.py; `tip_m()` gives the muscle's last node in metres,
    the node taichi_rods' model ends with."""

    def __init__(self, w: Workload):
        import elastica as ea
        from taichi_rods_validation.references.pyelastica_flagella import build

        t0 = time.perf_counter()
        self.workload = w
        self.sim, self.body, self.muscle = build(w.dt_s)
        self.stepper = ea.PositionVerlet()
        self.time = np.float64(0.0)
        self.dt = np.float64(w.dt_s)
        self.build_s = time.perf_counter() - t0

    step = PyElasticaRun.step

    def tip_m(self) -> np.ndarray:
        return self.muscle.position_collection[:, -1].copy() / MM_PER_M


def pyelastica_run(w: Workload):
    """The workload in PyElastica."""
    return PyElasticaFlagellum(w) if w.workload == FLAGELLUM else PyElasticaRun(w)


def pyelastica_available() -> str | None:
    """None when PyElastica imports, else why not."""
    try:
        import elastica  # noqa: F401
    except Exception as exc:  # noqa: BLE001 - any import failure means: skip its rows
        return f"PyElastica not importable: {type(exc).__name__}: {exc}"
    return None
