"""Recovering a known truth with `taichi-rods fit`: the head track of the default design (reduced
model) with a chosen muscle peak force and PDMS Young's modulus is simulated, put into a lab's
axes (rotated, shifted, its clock restarted at an arbitrary drive phase) and given 0.1 um of
Gaussian noise per coordinate; then `taichi-rods fit`, started 50% off on both (the force 50%
high, the modulus 50% low), fits both together, with the drive's phase.

The track covers 10 drive periods (2.38 s at 4.2 Hz, what a lab films of a steady stretch),
sampled at the model's 40 records per period (168 frames per second). Writes the fit's files to
--out and a summary (truth, start, fit, errors, wall time, machine load) to --json.

    python examples/fit_recovery.py --out runs/fit-recovery --json docs/data/fit-recovery.json
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

TRUTH = {"muscle.peak_force_n": 6.5e-6, "material.pdms_youngs_modulus_pa": 1.45e6}
START_FACTOR = {"muscle.peak_force_n": 1.5, "material.pdms_youngs_modulus_pa": 0.5}
BOUNDS = {"muscle.peak_force_n": (2e-6, 2e-5), "material.pdms_youngs_modulus_pa": (5e5, 4e6)}
PERIODS = 10.0            # the track's span, in drive periods
LAB_START_PERIODS = 2.8   # model time of the track's first sample: after the steady start, at an arbitrary phase
NOISE_M = 0.1e-6
ROTATION_RAD = 0.6
OFFSET_M = (2.1e-3, 0.8e-3)
SEED = 2026


def simulate_truth(track_csv: Path, threads: int | None) -> dict:
    from taichi_rods.swimmer.design import SwimmerDesign
    from taichi_rods.swimmer.run import SwimmerBatch
    from taichi_rods.tracking.synthetic import lab_track, write_track

    base = SwimmerDesign()
    period = 1.0 / base.muscle_frequency_hz
    truth = base.replace(**{k.replace(".", "_", 1): v for k, v in TRUTH.items()},
                         run_duration_s=(LAB_START_PERIODS + PERIODS) * period + period / base.run_records_per_period)
    t0 = time.perf_counter()
    batch = SwimmerBatch(truth, threads=threads)
    batch.run()
    run = batch.results()[0]
    t, xy = lab_track(run.times_s, run.head_m[:, :2], LAB_START_PERIODS * period, PERIODS * period,
                      rotation_rad=ROTATION_RAD, offset_m=OFFSET_M, noise_m=NOISE_M, seed=SEED)
    write_track(track_csv, t, xy)
    return {"samples": int(t.size), "span_s": float(t[-1]), "truth_run_wall_s": time.perf_counter() - t0,
            "truth_velocity_m_per_s": run.summary.get("velocity_m_per_s"), "truth_dt_s": batch.dt_s,
            "model_time_of_first_sample_s": LAB_START_PERIODS * period}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("runs/fit-recovery"))
    ap.add_argument("--json", type=Path, default=None, help="write the summary here too")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--phase-given", action="store_true",
                    help="give fit the data time of a contraction's peak (--drive-peak) instead of fitting the phase")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    track_csv = args.out / "truth-track.csv"
    data = simulate_truth(track_csv, args.threads)
    starts = {k: v * START_FACTOR[k] for k, v in TRUTH.items()}
    cmd = [sys.executable, "-m", "taichi_rods.cli", "fit", "--track", str(track_csv),
           *[f"--free={k}={lo!r}:{hi!r}" for k, (lo, hi) in BOUNDS.items()],
           *[f"--start={k}={v!r}" for k, v in starts.items()], "--out", str(args.out / "fit")]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    if args.phase_given:  # the pulses peak at model times (n - 1/2) T; the track's clock starts at LAB_START_PERIODS T
        from taichi_rods.swimmer.design import SwimmerDesign

        period = 1.0 / SwimmerDesign().muscle_frequency_hz
        cmd += ["--drive-peak", repr((math.ceil(LAB_START_PERIODS - 0.5) + 0.5 - LAB_START_PERIODS) * period)]
    load_before = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, text=True, capture_output=True)
    wall = time.perf_counter() - t0
    load_after = os.getloadavg()
    sys.stdout.write(proc.stdout[-4000:])
    sys.stderr.write(proc.stderr[-2000:])
    fit = json.loads((args.out / "fit" / "fit.json").read_text())
    rows = {}
    for f in fit["free"]:
        truth = TRUTH[f["field"]]
        rows[f["field"]] = {"truth": truth, "start": f["start"], "low": f["low"], "high": f["high"], "fit": f["best"],
                            "relative_error": (f["best"] - truth) / truth, "standard_error": f["standard_error"],
                            "bound_width": f["high"] - f["low"]}
    summary = {
        "what": "recovery of a known muscle.peak_force_n and material.pdms_youngs_modulus_pa from a noisy head track",
        "track": {**data, "periods": PERIODS, "noise_m": NOISE_M, "rotation_rad": ROTATION_RAD, "offset_m": OFFSET_M,
                  "seed": SEED},
        "parameters": rows,
        "all_within_1_percent": all(abs(r["relative_error"]) <= 0.01 for r in rows.values()),
        "all_standard_errors_within_bound_width": all(
            r["standard_error"] is not None and r["standard_error"] <= r["bound_width"] for r in rows.values()),
        "unconstrained": fit["unconstrained"], "fitted_phase": fit.get("phase"),
        "correlation": fit["correlation"], "residual_rms_m": fit["track"]["residual_rms_m"],
        "phase_given": args.phase_given, "fit_wall_s": wall, "fit_exit_status": proc.returncode, "launches": fit["launches_this_time"],
        "designs_run": fit["ran_this_time"], "optimizer": fit["optimizer"],
        "model_run_duration_s": fit["model_run_duration_s"],
        "load_average_before": load_before, "load_average_after": load_after, "cpu_count": os.cpu_count(),
        "threads": args.threads, "command": cmd[2:], "git_commit": fit["provenance"].get("git_commit"),
    }
    text = json.dumps(summary, indent=2) + "\n"
    (args.out / "recovery.json").write_text(text)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text)
    print(text)
    return 0 if summary["all_within_1_percent"] and summary["all_standard_errors_within_bound_width"] else 1


if __name__ == "__main__":
    sys.exit(main())
