"""Fig. S5: single-tail swimmers whose opening angle or tail length is perturbed: head
trajectories, and the thrust and lateral force of the fluid on the tail over one contraction.

Reduced model, all five designs in one batch. The paper gives no number to meet. The one check
is a balance the run must obey and that nothing here imposes: averaged over the last period, the
fluid's force on the tail equals the Stokes drag on the head sphere at its mean velocity (as
vectors in the lab frame; inertia averages out in a periodic state). The body-frame thrust does
not balance on its own: the head's lateral swing is not inertia-free (head mass / 6 pi mu R is
about 0.02 s against a 0.24 s period) and correlates with its yaw.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pandas as pd

from taichi_rods.swimmer import metrics as sm
from taichi_rods_validation.case import Case, Measured, inputs_from, per_profile, used_input
from taichi_rods_validation.result import Check
from taichi_rods_validation.swimmer_common import (fluid_force_balance, format_um, run_batch, swimmer_design,
                                                   swimmer_settings)

# (label, opening angle in deg, tail length in m); the first is the reference
PERTURBATIONS = (("reference", 0.0, 1.0e-3), ("angle +10 deg", 10.0, 1.0e-3), ("angle -10 deg", -10.0, 1.0e-3),
                 ("length 0.8 mm", 0.0, 0.8e-3), ("length 1.2 mm", 0.0, 1.2e-3))
BALANCE_TOLERANCE = 0.01


def simulate(settings, progress):
    """The five single-tail swimmers in one batch."""
    designs = [swimmer_design(settings, swimmer_tail_count=1, tail_opening_angle_deg=a, tail_length_m=l)
               for _, a, l in PERTURBATIONS]
    batch, runs = run_batch(designs, progress, 0.0, 1.0, f"{len(designs)} single-tail swimmers")
    return SimpleNamespace(batch=batch, runs=runs)


def measure(settings, sim) -> Measured:
    """Per swimmer: the head's path, the thrust and lateral force over the last period, the path's
    direction and the body's turn over the steady phase; the reference's force balance."""
    period = sim.batch.period_s
    traj, forces, summary = [], [], []
    balance = None
    for (label, angle, length), r in zip(PERTURBATIONS, sim.runs):
        p = r.head_m - r.head_m[0]
        traj += [{"design": label, "time_s": t, "head_x_m": x, "head_y_m": y, "periods": t / period}
                 for t, x, y in zip(r.times_s, p[:, 0], p[:, 1])]
        last = r.times_s >= r.times_s[-1] - period - 1e-12
        lateral_axis = np.cross(np.array([0.0, 0.0, 1.0]), r.body_forward)
        f = r.tail_force_n[:, 0]
        thrust = np.einsum("rk,rk->r", f, r.body_forward)
        lateral = np.einsum("rk,rk->r", f, lateral_axis)
        t_last = r.times_s[last]
        forces += [{"design": label, "phase": (t - t_last[0]) / period, "thrust_n": a, "lateral_force_n": b}
                   for t, a, b in zip(t_last, thrust[last], lateral[last])]
        # over the steady phase: the path's direction from the initial forward axis (-x), and how
        # far the body axis itself turned
        strobe = sm.stroboscopic(r.times_s, period, r.design.run_steady_start_periods * period)
        dp = p[strobe[-1]] - p[strobe[0]]
        path_angle = math.degrees(math.atan2(-dp[1], -dp[0]))
        f0, f1 = r.body_forward[strobe[0]], r.body_forward[strobe[-1]]
        heading = math.degrees(math.atan2(f0[0] * f1[1] - f0[1] * f1[0], f0[0] * f1[0] + f0[1] * f1[1]))
        summary.append({"design": label, "opening_angle_deg": angle, "tail_length_m": length,
                        "velocity_m_per_s": r.summary["velocity_m_per_s"],
                        "head_lateral_amplitude_m": r.summary["head_lateral_amplitude_m"],
                        "path_angle_deg": path_angle, "heading_change_deg": heading,
                        "mean_thrust_n": float(thrust[last][1:].mean()),
                        "mean_lateral_force_n": float(lateral[last][1:].mean())})
        if label == "reference":
            balance = fluid_force_balance(r, period)
    return Measured(pd.DataFrame(traj), {"single-tail-forces": pd.DataFrame(forces),
                                         "single-tail-summary": pd.DataFrame(summary)},
                    sim=sim, summary=summary, balance=balance)


def checks(settings, m: Measured) -> list[Check]:
    b = m.balance
    return [Check("fluid_force_balance", "mean fluid force on the tail over the last period against the Stokes "
                  "drag of the head sphere at its mean velocity (vectors in the lab frame; reference single tail)",
                  "N", "momentum balance over a period: F_tail = 6 pi mu R <v> (S9)", b.head_drag_n, b.tail_force_n,
                  BALANCE_TOLERANCE, rel_error=b.relative_difference)]


def notes(settings, m: Measured, checks: list[Check]) -> list[str]:
    b, reference = m.balance, m.sim.runs[0].design
    return [f"Single tail, {reference.swimmer_model} model, {settings['periods']:g} periods simulated, "
            f"dt = {m.sim.batch.dt_s:.3g} s.",
            "Thrust and lateral force: the slender-body force (S8) of the fluid on the tail, resolved along the body "
            "axis (head first) and across it; positive thrust pushes the swimmer forward.",
            f"Force balance (reference): tail {b.tail_force_n:.4g} N, head drag {b.head_drag_n:.4g} N, "
            f"vector difference {b.relative_difference:.2%} of the drag.",
            "Over the steady phase: " + "; ".join(
                f"{s['design']}: {format_um(s['velocity_m_per_s'])}/s, path at {s['path_angle_deg']:+.1f} deg to the "
                f"initial axis, body turned {s['heading_change_deg']:+.2f} deg" for s in m.summary)]


def inputs(settings, m: Measured) -> dict[str, dict]:
    return {**inputs_from(m.sim.runs[0].design, "swimmer_tail_count", "tail_length_m", "tail_opening_angle_deg"),
            "time_step": used_input(m.sim.batch.dt_s, paper_key="time_step")}


CASE = Case(
    name="single-tail-trajectory",
    # twice the reference run's periods
    settings=per_profile(fast=swimmer_settings("fast", periods=12.0), paper=swimmer_settings("paper", periods=24.0)),
    simulate=simulate, measure=measure, checks=checks, notes=notes, inputs=inputs,
    table_columns=("design", "time_s", "head_x_m", "head_y_m"))
