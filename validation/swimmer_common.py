"""What the swimmer cases share: the reference design per profile, tail lengths for a target
Sperm number, and running a batch of designs with progress."""
from __future__ import annotations

import math

import numpy as np

from taichi_rods import geometry
from taichi_rods.swimmer.sweep import run_in_batches
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.swimmer.run import SwimmerBatch, SwimmerRun, tail_properties
from taichi_rods_validation.common import ProgressFn
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.result import Check

# numerical settings per profile: the paper's are dt = 1e-7 s (Table S2) and 35 s of simulated
# time; `fast` keeps every physical input and coarsens only the discretisation and the duration
NUMERICS = {
    "fast": {"tail_elements": 20, "legs_elements": 4, "muscle_elements": 10, "run_dt_s": 0.0,
             "periods": 6.0, "full_periods": 5.0},
    "paper": {"tail_elements": 50, "legs_elements": 8, "muscle_elements": int(paper_value("muscle_elements")),
              "run_dt_s": paper_value("time_step"), "periods": 12.0, "full_periods": 12.0},
}


def reference_design(profile: str, **changes) -> SwimmerDesign:
    """The paper's two-tail swimmer with the profile's numerics (and any changes)."""
    cfg = NUMERICS[profile]
    base = SwimmerDesign(tail_elements=cfg["tail_elements"], legs_elements=cfg["legs_elements"],
                         muscle_elements=cfg["muscle_elements"], run_dt_s=cfg["run_dt_s"],
                         run_duration_s=cfg["periods"] / 4.2)
    d = base.replace(**changes) if changes else base
    return d.replace(run_duration_s=cfg["periods"] / d.muscle_frequency_hz)


def length_for_sperm_number(design: SwimmerDesign, sperm_number: float) -> float:
    """The tail length (m) giving a Sperm number (Eq. S10) for the design's other tail inputs;
    zeta_perp depends on L through ln(L / r), hence the fixed-point iteration."""
    length = design.tail_length_m
    for _ in range(50):
        sp = tail_properties(design.replace(tail_length_m=length))["sperm_number"]
        new = length * sperm_number / sp
        if abs(new - length) < 1e-12 * length:
            break
        length = new
    return length


def run_batch(designs: list[SwimmerDesign], progress: ProgressFn, lo: float = 0.0, hi: float = 1.0,
              note: str = "") -> tuple[SwimmerBatch, list[SwimmerRun]]:
    """Run designs as one batch (taichi_rods.swimmer.sweep.run_in_batches, as `taichi-rods sweep` runs its
    batches; designs that cannot share one are refused), reporting progress in [lo, hi]; refuses
    to return a partial run."""
    (out,) = run_in_batches(designs, one_batch=True, retry_unstable=False,
                            progress=lambda f, text: progress(lo + (hi - lo) * f, f"{note} {text}"))
    if not out.finished:
        raise KeyboardInterrupt
    return out.batch, out.runs


def fluid_force_balance(run: SwimmerRun, period_s: float) -> tuple[float, float, float]:
    """Over the last period: |mean fluid force on the tails| (S8), |Stokes drag of the head sphere
    at its mean velocity| (S9), and |their vector difference| over the drag. In a periodic state
    inertia averages out, so the two must balance."""
    last = np.nonzero(run.times_s >= run.times_s[-1] - period_s - 1e-12)[0]
    d = run.design
    drag = geometry.stokes_drag_coefficient(d.fluid_viscosity_pa_s, 0.5 * d.head_sphere_diameter_m)
    mean_velocity = (run.head_m[last[-1]] - run.head_m[last[0]]) / (run.times_s[last[-1]] - run.times_s[last[0]])
    tail_force = run.tail_force_n[last[1:]].sum(axis=1).mean(axis=0)
    head = drag * mean_velocity
    return (float(np.linalg.norm(tail_force)), float(np.linalg.norm(head)),
            float(np.linalg.norm(tail_force - head) / np.linalg.norm(head)))


def at_least(name: str, quantity: str, reference: str, reference_value: float, value: float, minimum: float,
             paper_value: float | None = None) -> Check:
    """A check that passes when value >= minimum; its rel. error is how far below minimum it falls."""
    shortfall = max(0.0, minimum / value - 1.0) if value > 0 else float("inf")
    return Check(name, quantity, "1", reference, reference_value, value, 0.0, paper_value=paper_value,
                 rel_error=shortfall)


def velocity_exponent(amplitudes_m, velocities_m_per_s) -> float:
    """Slope of log v against log A (least squares)."""
    return float(np.polyfit(np.log(amplitudes_m), np.log(velocities_m_per_s), 1)[0])


def um(x: float | None) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x * 1e6:.3g} um"
