"""PyElastica's muscular flagellum (its `examples/MuscularFlagella/`, Zhang et al. 2019) in
taichi-rods: build the model with the Python API, swim it with position Verlet at the stable step,
and compare the body's middle node with the original C++ Elastica's trajectory shipped with that
example.

The model (taichi_rods_validation/flagellum_model.py) is a System of two Rods: the body, whose
tail takes its stiffness from a 5.3 um reference radius (`Rod.with_section`), and a 2-element
muscle (`System.add_muscle(..., cancel_elasticity=False)`) anchored beside body elements 4 and 5
(`System.anchor_muscle`), with its own damping (`System.add_rod_damping`) and slender-body drag
on the body (`System.add_slender_body_drag(..., per_element_radius=True, element_velocity="mass")`).

    python examples/muscular_flagella.py --duration-s 6.5 --csv flagellum.csv
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from taichi_rods import Simulator
from taichi_rods_validation import flagellum_model as F
from taichi_rods_validation.muscular_flagella import load_cpp, record_step


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration-s", type=float, default=F.FINAL_TIME_S, help="simulated time (s), at most 6.5")
    p.add_argument("--csv", default=None, help="write time_s, com_x_m, com_y_m of the middle node here")
    a = p.parse_args(argv)

    model = F.flagellum_model(a.duration_s)
    dt = record_step(Simulator(model, F.PEER_TIME_STEP_S).stable_dt_s)
    sim = Simulator(model, dt, parts=1)
    every = int(round(0.02 / dt))
    t0 = time.perf_counter()
    rec = sim.run(n_steps=every * int(round(a.duration_s / 0.02)), record_every=every)
    wall = time.perf_counter() - t0
    mid = np.concatenate([model.positions[:, F.MID_NODE], rec.positions_m[0, :, F.MID_NODE]])
    ours = pd.DataFrame({"time_s": np.concatenate([[0.0], rec.times_s]), "com_x_m": mid[:, 0], "com_y_m": mid[:, 1]})
    if a.csv:
        ours.to_csv(a.csv, index=False)

    cpp = load_cpp()
    end = ours["time_s"].iloc[-1]
    dx = ours["com_x_m"].iloc[-1] - ours["com_x_m"].iloc[0]
    dx_cpp = np.interp(end, cpp["time_s"], cpp["com_x_m"]) - cpp["com_x_m"].iloc[0]
    print(f"{a.duration_s:g} s at dt = {dt:.4g} s in {wall:.1f} s (including the kernel's compile)")
    print(f"x displacement at {end:g} s: {dx * 1e6:.2f} um; C++ Elastica: {dx_cpp * 1e6:.2f} um "
          f"({dx / dx_cpp - 1:+.2%})")


if __name__ == "__main__":
    main()
