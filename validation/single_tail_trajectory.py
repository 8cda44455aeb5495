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
import time

import numpy as np
import pandas as pd

from taichi_rods import provenance
from taichi_rods.swimmer import metrics as sm
from taichi_rods_validation.common import check_profile, no_progress
from taichi_rods_validation.result import CaseResult, Check, write_result
from taichi_rods_validation.swimmer_common import NUMERICS, fluid_force_balance, reference_design, run_batch, um

CASE = "single-tail-trajectory"
PERTURBATIONS = (("reference", 0.0, 1.0e-3), ("angle +10 deg", 10.0, 1.0e-3), ("angle -10 deg", -10.0, 1.0e-3),
                 ("length 0.8 mm", 0.0, 0.8e-3), ("length 1.2 mm", 0.0, 1.2e-3))


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    periods = 2.0 * NUMERICS[profile]["periods"]
    designs = [reference_design(profile, swimmer_tail_count=1, tail_opening_angle_deg=a, tail_length_m=l)
               for _, a, l in PERTURBATIONS]
    designs = [d.replace(run_duration_s=periods / d.muscle_frequency_hz) for d in designs]
    batch, runs = run_batch(designs, progress, 0.0, 1.0, f"{len(designs)} single-tail swimmers")
    period = batch.period_s
    traj, forces, summary = [], [], []
    balance = None
    for (label, angle, length), r in zip(PERTURBATIONS, runs):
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
    checks = [Check("fluid_force_balance", "mean fluid force on the tail over the last period against the Stokes "
                    "drag of the head sphere at its mean velocity (vectors in the lab frame; reference single tail)",
                    "N", "momentum balance over a period: F_tail = 6 pi mu R <v> (S9)", balance[1], balance[0], 0.01,
                    rel_error=balance[2])]
    notes = [f"Single tail, reduced model, {periods:g} periods simulated, dt = {batch.dt_s:.3g} s.",
             "Thrust and lateral force: the slender-body force (S8) of the fluid on the tail, resolved along the body "
             "axis (head first) and across it; positive thrust pushes the swimmer forward.",
             f"Force balance (reference): tail {balance[0]:.4g} N, head drag {balance[1]:.4g} N, "
             f"vector difference {balance[2]:.2%} of the drag.",
             "Over the steady phase: " + "; ".join(
                 f"{s['design']}: {um(s['velocity_m_per_s'])}/s, path at {s['path_angle_deg']:+.1f} deg to the initial "
                 f"axis, body turned {s['heading_change_deg']:+.2f} deg" for s in summary)]
    result = CaseResult(case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0,
                        notes=notes, inputs={"time_step": {"value": batch.dt_s, "unit": "s", "paper_key": "time_step"}},
                        provenance=provenance.collect())
    if out_dir is not None:
        write_result(out_dir, result, {CASE: pd.DataFrame(traj), "single-tail-forces": pd.DataFrame(forces),
                                       "single-tail-summary": pd.DataFrame(summary)})
    return result
