"""The implicit integrator beside the Verlet runs of a viscous case.

A case run with Verlet (the paper's scheme, the default) also runs the implicit integrator on
the same inputs, and checks its observables against the Verlet run's (`agreement`), against
the implicit run at half the step (`step_halving`: the implicit step is converged); the cases
give the wall times of the two in their notes (speed is judged in the bench, not in a check that a
loaded machine could fail). Under `--integrator implicit` a case runs the implicit integrator
alone, and these checks are left out.
"""
from __future__ import annotations

import time
from typing import Callable

from taichi_rods.swimmer.design import SwimmerDesign
from taichi_rods_validation.case import integrator_of
from taichi_rods_validation.result import Check

VERLET_REFERENCE = "this case's Verlet run (the paper's scheme), same inputs"
HALVING_TOLERANCE = 1e-3  # halving the implicit step moves an observable by at most 0.1%


def wanted(settings) -> bool:
    """Whether the case runs the implicit integrator beside its Verlet runs."""
    return integrator_of(settings) == "verlet"


def implicit_designs(designs: list[SwimmerDesign], halved: bool = False) -> list[SwimmerDesign]:
    """The designs with run.integrator implicit, at their steps per period (twice that if halved)."""
    return [d.replace(run_integrator="implicit", run_dt_s=0.0,
                      run_implicit_steps_per_period=d.run_implicit_steps_per_period * (2 if halved else 1))
            for d in designs]


def timed(run: Callable[[], object]) -> tuple[object, float]:
    """run()'s result and its wall time in s."""
    t0 = time.perf_counter()
    out = run()
    return out, time.perf_counter() - t0


def agreement(name: str, quantity: str, unit: str, verlet: float, implicit: float, tolerance: float) -> Check:
    return Check(name, f"{quantity}, implicit integrator against Verlet", unit, VERLET_REFERENCE, verlet, implicit,
                 tolerance)


def step_halving(name: str, quantity: str, unit: str, at_step: float, at_half_step: float) -> Check:
    return Check(name, f"{quantity}, implicit integrator at its step against at half its step", unit,
                 "the implicit run at half the step", at_half_step, at_step, HALVING_TOLERANCE)
