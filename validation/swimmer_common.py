"""What the swimmer cases share: their settings per profile and the design they give, tail
lengths for a target Sperm number, running a batch of designs with progress, and the checks and
formatting they have in common."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, NamedTuple

import numpy as np

from taichi_rods.model import geometry
from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods.swimmer.run import SwimmerBatch, SwimmerRun, tail_properties
from taichi_rods.swimmer.sweep import run_in_batches
from taichi_rods_validation.common import ProgressFn
from taichi_rods_validation.paper import paper_value
from taichi_rods_validation.result import Check

# the design's numerical fields per profile: the paper's discretisation is 50 tail and 25 muscle
# elements (Table S2) at dt = 1e-7 s; `paper` runs those elements at 0.9 x the stable estimate
# (the convergence case: it moves no observable by 0.5%; --dt-s 1e-7 runs the paper's own step);
# `fast` keeps every physical input and coarsens only the discretisation
SWIMMER_NUMERICS = {
    "fast": {"tail_elements": 20, "legs_elements": 4, "muscle_elements": 10, "run_dt_s": 0.0},
    "paper": {"tail_elements": 50, "legs_elements": 8, "muscle_elements": int(paper_value("muscle_elements")),
              "run_dt_s": 0.0},
}
# how run_by_time_step cuts its designs by time step (sweep.split_batches): where the estimated
# wall time on 2 cores is least, batches of 8 or more running in the lane kernel
STEP_SPREAD = "cost"
# contraction periods of the reference run per profile (the paper simulates 35 s, 147 periods)
REFERENCE_PERIODS = {"fast": 6.0, "paper": 12.0}


def swimmer_settings(profile: str, periods: float | None = None, **case_settings) -> dict:
    """One profile's settings of a swimmer case: the design's numerical fields (`design`), the
    contraction periods to simulate (default: the reference run's) and the case's own settings."""
    return {"design": dict(SWIMMER_NUMERICS[profile]),
            "periods": REFERENCE_PERIODS[profile] if periods is None else periods, **case_settings}


def swimmer_design(settings: Mapping, **changes) -> SwimmerDesign:
    """The paper's two-tail swimmer with a case's numerics (and any changes), run for the case's
    periods of its own contraction frequency."""
    base = SwimmerDesign(**settings["design"])
    d = base.replace(**changes) if changes else base
    return d.replace(run_duration_s=settings["periods"] / d.muscle_frequency_hz)


def reference_design(profile: str, **changes) -> SwimmerDesign:
    """The paper's two-tail swimmer with the profile's numerics run for REFERENCE_PERIODS (and any changes)."""
    return swimmer_design(swimmer_settings(profile), **changes)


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


@dataclass
class Batches:
    """The batches a list of designs ran in, cut by time step (run_by_time_step)."""

    batches: list[SwimmerBatch]

    @property
    def dt_s(self) -> float:
        """The smallest batch time step, in s."""
        return min(b.dt_s for b in self.batches)

    @property
    def wall_s(self) -> float:
        return sum(b.wall_s for b in self.batches)

    @property
    def period_s(self) -> float:
        return self.batches[0].period_s

    @property
    def duration_s(self) -> float:
        return max(b.duration_s for b in self.batches)

    def describe_steps(self) -> str:
        """'dt = X s', or 'dt = X to Y s in N batches cut by time step'."""
        steps = sorted(b.dt_s for b in self.batches)
        if len(steps) == 1:
            return f"dt = {steps[0]:.3g} s"
        return f"dt = {steps[0]:.3g} to {steps[-1]:.3g} s in {len(steps)} batches cut by time step"


def run_by_time_step(designs: list[SwimmerDesign], progress: ProgressFn, progress_from: float = 0.0,
                     progress_to: float = 1.0, note: str = "") -> tuple[Batches, list[SwimmerRun]]:
    """Run designs that could share one batch as several, cut by time step as STEP_SPREAD says
    (sweep.split_batches): a batch runs at its smallest member's step, and across a Sperm-number
    sweep the stable step varies about sevenfold with the tail length. The runs come back in the
    designs' order; a partial run is refused."""
    span = progress_to - progress_from
    outcomes = run_in_batches(designs, one_batch=True, step_spread=STEP_SPREAD, retry_unstable=False,
                              progress=lambda f, text: progress(progress_from + span * f, f"{note} {text}"))
    runs: list[SwimmerRun | None] = [None] * len(designs)
    for o in outcomes:
        for i, r in zip(o.indices, o.runs):
            runs[i] = r
    if not all(o.finished for o in outcomes) or any(r is None for r in runs):  # interrupted
        raise KeyboardInterrupt
    return Batches([o.batch for o in outcomes]), runs


def run_batch(designs: list[SwimmerDesign], progress: ProgressFn, progress_from: float = 0.0,
              progress_to: float = 1.0, note: str = "") -> tuple[SwimmerBatch, list[SwimmerRun]]:
    """Run designs as one batch (taichi_rods.swimmer.sweep.run_in_batches, as `taichi-rods sweep` runs its
    batches; designs that cannot share one are refused), reporting progress from progress_from to
    progress_to; refuses to return a partial run."""
    span = progress_to - progress_from
    (out,) = run_in_batches(designs, one_batch=True, retry_unstable=False,
                            progress=lambda f, text: progress(progress_from + span * f, f"{note} {text}"))
    if not out.finished:
        raise KeyboardInterrupt
    return out.batch, out.runs


class ForceBalance(NamedTuple):
    """The fluid's mean force on the tails against the head's Stokes drag, over one period."""

    tail_force_n: float          # |mean fluid force on the tails| (S8)
    head_drag_n: float           # |Stokes drag of the head sphere at its mean velocity| (S9)
    relative_difference: float   # |their vector difference| / head_drag_n


def fluid_force_balance(run: SwimmerRun, period_s: float) -> ForceBalance:
    """The force balance over the run's last period. In a periodic state inertia averages out, so
    the two forces must balance."""
    last = np.nonzero(run.times_s >= run.times_s[-1] - period_s - 1e-12)[0]
    d = run.design
    drag = geometry.stokes_drag_coefficient(d.fluid_viscosity_pa_s, 0.5 * d.head_sphere_diameter_m)
    mean_velocity = (run.head_m[last[-1]] - run.head_m[last[0]]) / (run.times_s[last[-1]] - run.times_s[last[0]])
    tail_force = run.tail_force_n[last[1:]].sum(axis=1).mean(axis=0)
    head = drag * mean_velocity
    return ForceBalance(float(np.linalg.norm(tail_force)), float(np.linalg.norm(head)),
                        float(np.linalg.norm(tail_force - head) / np.linalg.norm(head)))


def at_least_check(name: str, quantity: str, reference: str, reference_value: float, value: float, minimum: float,
                   paper_value: float | None = None) -> Check:
    """A check that passes when value >= minimum; its rel. error is how far below minimum it falls."""
    shortfall = max(0.0, minimum / value - 1.0) if value > 0 else float("inf")
    return Check(name, quantity, "1", reference, reference_value, value, 0.0, paper_value=paper_value,
                 rel_error=shortfall, minimum=minimum)


def velocity_exponent(amplitudes_m, velocities_m_per_s) -> float:
    """Slope of log v against log A (least squares)."""
    return float(np.polyfit(np.log(amplitudes_m), np.log(velocities_m_per_s), 1)[0])


def format_um(x: float | None) -> str:
    """A length in m as micrometres for a note, e.g. "20.6 um" ("n/a" when missing or not finite)."""
    return "n/a" if x is None or not math.isfinite(x) else f"{x * 1e6:.3g} um"
