"""The files of a fit (swimmer/fit.py), each written atomically: fit.json (strict JSON), fit.csv
(the data against the fitted model), fit.png and design-fitted.toml."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io import strict_json
from ..io.atomic import write_atomic
from .design import SwimmerDesign
from .fit import FitProblem, FitResult, align
from .fit_inputs import Free


def _rows(result: FitResult, problem: FitProblem):
    """fit.csv's columns: data against the fitted model, per track sample or per target."""
    import pandas as pd

    if not result.best or result.residuals.size == 0:
        return pd.DataFrame()
    if problem.track is not None:
        t = problem.track.times_s
        rec = problem.records(np.array([result.best[fr.column] for fr in problem.frees]))[0]
        aligned, _ = align(problem.track.xy_m, problem.model_track(rec, result.phase_s or 0.0))
        res = result.residuals.reshape(-1, 2)
        return pd.DataFrame({"time_s": t, "x_m": problem.track.xy_m[:, 0], "y_m": problem.track.xy_m[:, 1],
                             "model_x_m": aligned[:, 0], "model_y_m": aligned[:, 1],
                             "residual_x_m": res[:, 0], "residual_y_m": res[:, 1]})
    rec = problem.records(np.array([result.best[fr.column] for fr in problem.frees]))[0]
    return pd.DataFrame({"column": [t.column for t in problem.targets], "value": [t.value for t in problem.targets],
                         "sigma": [t.sigma for t in problem.targets],
                         "model": [rec["summary"][t.column] for t in problem.targets],
                         "residual_in_sigmas": result.residuals.tolist()})


def _plot(frame, result: FitResult, problem: FitProblem, fh) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 5.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2, 1]})
    um = 1e6
    fitted = ", ".join(f"{k} = {v:.4g}" for k, v in result.best.items())
    if problem.track is not None and len(frame):
        t = frame["time_s"].to_numpy()
        d = frame[["x_m", "y_m"]].to_numpy()
        m = frame[["model_x_m", "model_y_m"]].to_numpy()
        origin = d[0]
        heading = d[-1] - d[0]
        heading = heading / (np.linalg.norm(heading) or 1.0)
        top.plot(t, (d - origin) @ heading * um, ".", ms=3, color="0.3", label="data")
        top.plot(t, (m - origin) @ heading * um, "-", color="tab:red", lw=1.2, label="fitted model")
        top.set_ylabel("net position along travel (um)")
        bottom.plot(t, frame["residual_x_m"] * um, ".", ms=2, label="x")
        bottom.plot(t, frame["residual_y_m"] * um, ".", ms=2, label="y")
        bottom.set_xlabel("time (s)")
        bottom.set_ylabel("residual (um)")
        bottom.legend(fontsize=7, loc="best")
    elif len(frame):
        # the first target against the first free field at every design run, the target's band,
        # the fitted design; below, each launch's point residuals in sigmas
        target, first = problem.targets[0], problem.frees[0]
        runs = sorted((rec["design"][first.field.section][first.field.key], rec["summary"].get(target.column))
                      for recs in problem._batches.values() for rec in recs)
        xs = np.array([x for x, y in runs if isinstance(y, (int, float))])
        ys = np.array([y for x, y in runs if isinstance(y, (int, float))])
        top.axhspan(target.value - target.sigma, target.value + target.sigma, color="0.85", label="target +- sigma")
        top.axhline(target.value, color="0.4", lw=0.8)
        top.plot(xs, ys, "o-", ms=3, color="tab:blue", lw=0.8, label="model at each design run")
        top.plot([result.best[first.column]], [frame["model"][0]], "x", color="tab:red", ms=10, mew=2,
                 label="fitted design")
        top.set_xlabel(first.name + (f" ({first.field.unit})" if first.field.unit else ""))
        top.set_ylabel(target.column)
        launched = list(problem._batches.values())   # in launch order
        res = np.array([[(rs[0]["summary"][t.column] - t.value) / t.sigma for t in problem.targets] for rs in launched])
        for j, t in enumerate(problem.targets):
            bottom.plot(np.arange(1, len(res) + 1), res[:, j], "o-", ms=3, label=t.column)
        bottom.set_yscale("symlog", linthresh=1e-3)
        bottom.axhline(0, color="0.4", lw=0.8)
        bottom.set_xlabel("launch")
        bottom.set_ylabel("residual (sigmas)")
        bottom.legend(fontsize=7, loc="best")
    top.set_title(("interrupted: " if result.interrupted else "fit: ") + fitted, fontsize=8)
    top.legend(fontsize=7, loc="best")
    fig.savefig(fh, format="png", dpi=110)


def write_outputs(result: FitResult, problem: FitProblem, base: SwimmerDesign, frees: list[Free], starts: dict,
                  out: Path, *, command=None, provenance=None) -> dict:
    frame = _rows(result, problem)
    paths = {"json": out / "fit.json", "csv": out / "fit.csv", "png": out / "fit.png"}
    units = {fr.column: fr.field.unit for fr in frees}
    doc = {
        "mode": "track" if problem.track is not None else "targets",
        "interrupted": result.interrupted,
        "free": [{"field": fr.name, "column": fr.column, "unit": fr.field.unit, "low": fr.low, "high": fr.high,
                  "start": starts[fr.column], "best": result.best.get(fr.column),
                  "standard_error": result.standard_errors.get(fr.column)} for fr in frees],
        "best": result.best, "standard_errors": result.standard_errors, "units": units,
        "correlation": {"parameters": result.parameters, "matrix": result.correlation.tolist()},
        "unconstrained": result.unconstrained,
        "cost": result.cost, "cost_unit": "m^2" if problem.track is not None else "(sigmas)^2",
        "residuals": result.residuals.tolist(),
        "residual_unit": "m (x, y of each sample in turn)" if problem.track is not None else "sigmas, per target",
        "optimizer": result.optimizer,
        "evaluations": [e.to_dict() for e in result.evaluations],
        "ran_this_time": result.ran, "launches_this_time": result.launches,
        "design": base.to_dict(), "model_run_duration_s": problem.base.run_duration_s,
        "command": command, "provenance": provenance,
    }
    if problem.track is not None:
        n = problem.track.times_s.size
        doc["track"] = {"source": problem.track.source, "samples": int(n), "first_time_s": float(problem.track.times_s[0]),
                        "span_s": problem.track.span_s,
                        "model_time_of_first_sample_s": None if result.phase_s is None else
                        problem.track_start_s + result.phase_s,
                        "residual_rms_m": None if result.residuals.size == 0 else
                        float(np.sqrt(np.mean(result.residuals ** 2)))}
        doc["phase"] = {"fitted": problem.phase_fitted,
                        "drive_phase_at_first_sample_s": None if result.phase_s is None else
                        float((problem.track_start_s + result.phase_s) % problem.period_s),
                        "standard_error_s": result.standard_errors.get("drive_phase_s"),
                        "note": "time since the start of the drive period; each contraction peaks half a period in"}
        doc["alignment"] = result.alignment
    else:
        doc["targets"] = [{"column": t.column, "value": t.value, "sigma": t.sigma, "sigma_given": t.sigma_given}
                          for t in problem.targets]
    # a file this fit has nothing for is removed, so that none of an earlier fit's is left beside it
    if len(frame):
        csv_text = frame.to_csv(index=False)
        write_atomic(paths["csv"], lambda fh: fh.write(csv_text.encode()))
    else:
        paths.pop("csv").unlink(missing_ok=True)
    write_atomic(paths["png"], lambda fh: _plot(frame, result, problem, fh))
    toml_path = out / "design-fitted.toml"
    if result.best and not result.interrupted:
        paths["toml"] = toml_path
        fitted = base.replace(**result.best).to_toml()
        write_atomic(toml_path, lambda fh: fh.write(fitted.encode()))
    else:
        toml_path.unlink(missing_ok=True)
    write_atomic(paths["json"], lambda fh: fh.write(strict_json.dumps(doc, indent=2).encode()))
    return paths
