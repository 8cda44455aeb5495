"""Calibrating a design to an experiment: the free design fields that make the model reproduce a
tracked head trajectory, or a set of measured summary observables, by bounded least squares.

- The inputs (free fields, starts, targets, the track) are read and checked in fit_inputs.py,
  the files written in fit_output.py.
- A track is compared with the model's head centre over the data's span, starting
  `run.steady_start_periods` periods into the model's run (so the model is in its steady
  motion), shifted by the drive's phase at the track's first sample (fitted, or given by the
  time of one contraction's peak). The lab's axes are unknown: the model's path is rotated (or
  mirrored, as an image's y axis may be) and translated onto the data by orthogonal Procrustes at
  every evaluation, so the residuals are the data's in-plane distances from the aligned model.
- Targets are columns of the swimmer's summary with an uncertainty: residual (model - value) / sigma.
- `scipy.optimize.least_squares` (trust region reflective, bounds) varies the free fields scaled
  by their start values. Its Jacobian is a forward difference, run with the point itself as one
  batch of 1 + n_free designs (one launch; the phase's column needs no simulation). The designs
  go through the sweep's Evaluator: every finished design is stored by content in OUT/points/,
  so a rerun of an interrupted fit recomputes nothing that finished, and `--scheduler` runs the
  launches as Dask tasks.
- Standard errors and correlations come from the Jacobian at the optimum: cov = s^2 (J^T J)^-1,
  s^2 the residual variance for a track (3 more degrees of freedom for the alignment), 1 for
  targets (their sigmas are given). A parameter whose direction the data hardly see (a near
  singular J) or whose standard error exceeds its bound width is named as unconstrained.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from .design import SwimmerDesign, check_field
from .fit_inputs import Free, Target, Track
from .run import SwimmerRun, check_runnable
from .sweep import Evaluator, Interrupted, PointStore, point_key

FD_RELATIVE_STEP = 1e-3         # forward-difference step, relative to the parameter's value
PHASE_STEP = 1e-3               # central-difference step of the phase, in drive periods
PHASE_SCAN = 64                 # phases tried across one period at the start, before the fit
ILL_CONDITIONED = 1e-6          # singular value ratio (columns normalised) below which a direction is unseen
XTOL, FTOL = 1e-4, 1e-6         # least_squares stops at a relative step or a relative cost change below these
TRACK_UNIT_M = 1e-6             # a track's residuals as the optimizer sees them: in um
OUTPUT_NAMES = ("fit.json", "fit.csv", "fit.png", "design-fitted.toml")


class FitError(RuntimeError):
    """The fit cannot go on: a model evaluation gave no value for a target, or went unstable."""




class HeadTrack:
    """The measure a track fit adds to each stored summary: the head centre's in-plane records."""

    keys = ("head_track",)

    def __call__(self, run: SwimmerRun) -> dict:
        return {"head_track": {"times_s": run.times_s.tolist(), "x_m": run.head_m[:, 0].tolist(),
                               "y_m": run.head_m[:, 1].tolist()}}


def align(data_xy: np.ndarray, model_xy: np.ndarray) -> tuple[np.ndarray, dict]:
    """The model's path rotated (or mirrored) and translated onto the data, least squares
    (orthogonal Procrustes): the aligned (N, 2) positions and the rotation, mirror and offset."""
    dm, mm = data_xy.mean(axis=0), model_xy.mean(axis=0)
    a = (data_xy - dm).T @ (model_xy - mm)
    u, _, vt = np.linalg.svd(a)
    r = u @ vt
    aligned = dm + (model_xy - mm) @ r.T
    mirrored = bool(np.linalg.det(r) < 0)
    angle = math.atan2(r[1, 0], r[0, 0])
    return aligned, {"rotation_rad": angle, "mirrored": mirrored, "offset_m": (dm - mm @ r.T).tolist()}


# -- the problem ----------------------------------------------------------------------------------
@dataclass
class Evaluation:
    """One design run for the fit: which evaluation (the launch it ran in, or would have run in
    had it not been stored), its role (the point, or a step of one field),
    the free values, its key and status, and (for a point) its cost."""

    launch: int
    role: str
    values: dict
    key: str
    status: str
    cost: float | None = None

    def to_dict(self) -> dict:
        return {"launch": self.launch, "role": self.role, **self.values, "cost": self.cost, "status": self.status,
                "key": self.key}


class FitProblem:
    """The residuals of a base design with its free fields set, against a track or targets."""

    def __init__(self, base: SwimmerDesign, frees: list[Free], evaluate: Evaluator, *, track: Track | None = None,
                 targets: list[Target] | None = None, phase_s: float | None = None):
        self.base, self.frees, self.evaluate = base, frees, evaluate
        self.track, self.targets = track, list(targets or [])
        self.period_s = 1.0 / base.muscle_frequency_hz
        self.phase_fitted = track is not None and phase_s is None
        self.phase_s = phase_s
        self._batches: dict[tuple, list[dict]] = {}
        self._splines: dict[str, object] = {}
        self.evaluations: list[Evaluation] = []
        self.launch = 0
        # model time of the track's first sample: the steady start, and half a period of room for the phase
        self.track_start_s = (base.run_steady_start_periods + (0.5 if self.phase_fitted else 0.0)) * self.period_s

    # designs ---------------------------------------------------------------------------------
    def design_at(self, values) -> SwimmerDesign:
        return self.base.replace(**{fr.column: float(v) for fr, v in zip(self.frees, values)})

    def steps(self, values) -> np.ndarray:
        """The forward-difference step of each free field at values (backward where the step would
        leave the bounds)."""
        out = []
        for fr, v in zip(self.frees, values):
            h = FD_RELATIVE_STEP * (abs(v) if v != 0 else fr.width)
            out.append(h if v + h <= fr.high else -h)
        return np.array(out)

    def records(self, values) -> list[dict]:
        """The stored records of the point and its n_free steps, run as one launch if not stored."""
        key = tuple(float(v) for v in values)
        if key in self._batches:
            return self._batches[key]
        h = self.steps(values)
        designs = [self.design_at(values)] + [self.design_at(np.where(np.arange(len(h)) == j, values + h, values))
                                              for j in range(len(h))]
        self.launch += 1
        recs = self.evaluate(designs)   # raises Interrupted on Ctrl-C, after storing what finished
        roles = ["point"] + [f"step {fr.name}" for fr in self.frees]
        for d, rec, role in zip(designs, recs, roles):
            self.evaluations.append(Evaluation(self.launch, role, {fr.column: getattr(d, fr.column) for fr in self.frees},
                                               point_key(d), rec["status"]))
            if rec["status"] == "unstable":
                raise FitError(f"the model went unstable at {self._where(d)}: "
                               f"{rec['summary'].get('instability', {}).get('message', '')}")
        self._batches[key] = recs
        return recs

    def _where(self, d: SwimmerDesign) -> str:
        return ", ".join(f"{fr.name} = {getattr(d, fr.column):.6g}" for fr in self.frees)

    # residuals -------------------------------------------------------------------------------
    def _spline(self, rec: dict):
        from scipy.interpolate import CubicSpline

        s = self._splines.get(rec["key"])
        if s is None:
            tr = rec["summary"]["head_track"]
            s = CubicSpline(np.asarray(tr["times_s"]), np.column_stack([tr["x_m"], tr["y_m"]]), axis=0)
            self._splines[rec["key"]] = s
        return s

    def model_track(self, rec: dict, phase_s: float) -> np.ndarray:
        """The model's head (N, 2) at the track's times, phase_s after track_start_s."""
        t = self.track.times_s
        return self._spline(rec)(self.track_start_s + phase_s + (t - t[0]))

    def residuals_of(self, rec: dict, phase_s: float | None = None) -> np.ndarray:
        """Track: the data minus the aligned model, (2N,) in m; targets: (model - value) / sigma."""
        if self.track is not None:
            aligned, _ = align(self.track.xy_m, self.model_track(rec, self.phase_s if phase_s is None else phase_s))
            return (self.track.xy_m - aligned).ravel()
        out = []
        for t in self.targets:
            v = rec["summary"].get(t.column)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                note = rec["summary"].get("velocity_note", "") if "velocity" in t.column else ""
                raise FitError(f"the model reports no {t.column} at {self._where(SwimmerDesign.from_dict(rec['design']))}"
                               + (f" ({note})" if note else ""))
            out.append((v - t.value) / t.sigma)
        return np.array(out)

    def scan_phase(self, rec: dict) -> float:
        """The phase in [0, T) of least cost for one record, from PHASE_SCAN phases across a period."""
        phases = np.arange(PHASE_SCAN) * self.period_s / PHASE_SCAN
        costs = [float(np.sum(self.residuals_of(rec, p) ** 2)) for p in phases]
        return float(phases[int(np.argmin(costs))])

    def residuals_and_jacobian(self, values, phase_s: float | None) -> tuple[np.ndarray, np.ndarray]:
        """The residuals at values (and phase) and their derivatives by the free fields (per SI
        unit), then by the phase (per s) if it is fitted."""
        recs = self.records(values)
        h = self.steps(values)
        r0 = self.residuals_of(recs[0], phase_s)
        cols = [(self.residuals_of(rec, phase_s) - r0) / hj for rec, hj in zip(recs[1:], h)]
        if self.phase_fitted:
            dp = PHASE_STEP * self.period_s
            cols.append((self.residuals_of(recs[0], phase_s + dp) - self.residuals_of(recs[0], phase_s - dp)) / (2 * dp))
        return r0, np.column_stack(cols)


# -- the fit --------------------------------------------------------------------------------------
@dataclass
class FitResult:
    best: dict
    standard_errors: dict
    correlation: np.ndarray
    parameters: list[str]
    cost: float
    residuals: np.ndarray
    unconstrained: list[str]
    phase_s: float | None
    alignment: dict | None
    optimizer: dict
    interrupted: bool
    evaluations: list[Evaluation] = field(default_factory=list)
    paths: dict = field(default_factory=dict)
    ran: int = 0
    launches: int = 0


def covariance(jac: np.ndarray, residuals: np.ndarray, dof_used: int, sigma_known: bool) -> tuple[np.ndarray, np.ndarray]:
    """(cov, singular values of J with its columns normalised): cov = s^2 (J^T J)^+, s^2 = 1 when
    the residuals are already divided by known sigmas, else sum(r^2) / (m - dof_used)."""
    m, n = jac.shape
    norms = np.linalg.norm(jac, axis=0)
    safe = np.where(norms > 0, norms, 1.0)
    jn = jac / safe
    u, s, vt = np.linalg.svd(jn, full_matrices=False)
    keep = s > ILL_CONDITIONED * (s[0] if s.size and s[0] > 0 else 1.0)
    inv = (vt[keep].T / s[keep] ** 2) @ vt[keep]
    inv[:, norms == 0] = np.inf
    inv[norms == 0, :] = np.inf
    if keep.sum() < n:  # a direction the data do not see: its parameters' variance is unbounded
        weak = np.any(np.abs(vt[~keep]) > 0.1, axis=0)
        inv[weak, :] = np.inf
        inv[:, weak] = np.inf
    cov = inv / np.outer(safe, safe)
    if not sigma_known:
        s2 = float(np.sum(residuals ** 2)) / max(m - dof_used, 1)
        cov = cov * s2
    return cov, s / (s[0] if s.size and s[0] > 0 else 1.0)


def run_fit(base: SwimmerDesign, frees: list[Free], starts: dict, out_dir: str | Path, *,
            track: Track | None = None, targets: list[Target] | None = None, drive_peak_s: float | None = None,
            scheduler: str | None = None, progress: Callable[[float, str], None] | None = None,
            say: Callable[[str], None] = lambda s: None, threads: int | None = None, arch: str = "cpu",
            max_launches: int = 40, command: list[str] | None = None) -> FitResult:
    """Fit the free fields (starting at `starts`, by column) of base to a track or to targets, and
    write fit.json, fit.csv, fit.png and design-fitted.toml. Ctrl-C keeps what finished (the files
    say interrupted; the same call again recomputes nothing stored)."""
    from contextlib import nullcontext

    from scipy.optimize import least_squares

    from ..runtime.provenance import collect

    if (track is None) == (not targets):
        raise InputError("give a track or targets (one of the two)")
    out = Path(out_dir)
    period = 1.0 / base.muscle_frequency_hz
    design = fit_design(base, track, phase_given=drive_peak_s is not None)
    phase_given = None
    if track is not None and drive_peak_s is not None:
        phase_given = drive_phase(float(track.times_s[0]), drive_peak_s, period)
    check_box(design, frees, starts)
    spec = None
    if scheduler is not None:
        from .scheduler import DaskRunner, parse_scheduler

        spec = parse_scheduler(scheduler)
    connection = nullcontext(None) if spec is None else DaskRunner(spec, threads=threads, say=say)
    scale = np.array([abs(starts[fr.column]) or fr.width for fr in frees])
    lo = np.array([fr.low for fr in frees]) / scale
    hi = np.array([fr.high for fr in frees]) / scale
    u0 = np.clip(np.array([starts[fr.column] for fr in frees]) / scale, lo, hi)
    interrupted = False
    result = None
    with connection as runner:
        launch_progress = None if progress is None else (
            lambda f, text: progress(f, f"launch {problem.launch}, {text}"))
        evaluate = Evaluator(PointStore(out), launch_progress, arch=arch, threads=threads, runner=runner,
                             measure=HeadTrack() if track is not None else None)
        problem = FitProblem(design, frees, evaluate, track=track, targets=targets, phase_s=phase_given)
        n = len(frees)
        state = {"best": None}
        unit = TRACK_UNIT_M if track is not None else 1.0  # the optimizer sees residuals of order one

        def split(x):
            values = x[:n] * scale
            phase = (x[n] * period) if problem.phase_fitted else problem.phase_s
            return values, phase

        def fun(x):
            values, phase = split(x)
            r, _ = problem.residuals_and_jacobian(values, phase)
            cost = 0.5 * float(r @ r)
            at = {fr.column: float(v) for fr, v in zip(frees, values)}
            for e in problem.evaluations:
                if e.role == "point" and e.values == at and e.cost is None:
                    e.cost = cost   # at the phase it was first evaluated with
            if state["best"] is None or cost < state["best"][0]:
                state["best"] = (cost, x.copy())
            say(f"evaluation {problem.launch}: cost {cost:.6g}{' m^2' if track is not None else ''} at " + ", ".join(
                f"{fr.name} = {v:.6g}" for fr, v in zip(frees, values))
                + (f", phase {phase:.4g} s" if problem.phase_fitted else ""))
            return r / unit

        def jac(x, *_):
            values, phase = split(x)
            _, j = problem.residuals_and_jacobian(values, phase)
            jx = j / unit
            jx[:, :n] *= scale
            if problem.phase_fitted:
                jx[:, n] *= period
            return jx

        x0 = u0
        bounds_lo, bounds_hi = lo, hi
        try:
            if problem.phase_fitted:
                recs = problem.records(u0 * scale)
                phase0 = problem.scan_phase(recs[0]) / period
                x0 = np.append(u0, phase0)
                bounds_lo, bounds_hi = np.append(lo, phase0 - 0.5), np.append(hi, phase0 + 0.5)
            sol = least_squares(fun, x0, jac=jac, bounds=(bounds_lo, bounds_hi), method="trf", x_scale=1.0,
                                xtol=XTOL, ftol=FTOL, gtol=1e-10, max_nfev=max_launches)
            x_best = sol.x
            optimizer = {"method": "scipy.optimize.least_squares trf", "status": int(sol.status),
                         "message": str(sol.message), "nfev": int(sol.nfev), "njev": int(sol.njev or 0)}
        except (Interrupted, KeyboardInterrupt):
            interrupted = True
            x_best = None if state["best"] is None else state["best"][1]
            optimizer = {"method": "scipy.optimize.least_squares trf", "status": None,
                         "message": "interrupted", "nfev": None, "njev": None}
        if x_best is not None:  # its launch has finished (it is the best evaluated, or the optimum)
            values, phase = split(x_best)
            r, j = problem.residuals_and_jacobian(values, phase)
            result = _summarise(problem, values, phase, r, j, optimizer, interrupted)
        else:
            result = FitResult({}, {}, np.zeros((0, 0)), [], math.nan, np.zeros(0), [], None, None, optimizer, True)
        result.evaluations = problem.evaluations
        result.ran, result.launches = evaluate.ran, evaluate.launches
        used = None if runner is None else runner.describe()
    from .fit_output import write_outputs

    result.paths = write_outputs(result, problem, base, frees, starts, out, command=command,
                                 provenance={**collect(threads), "scheduler": used})
    return result


def drive_phase(first_time_s: float, peak_s: float, period_s: float) -> float:
    """The drive's phase at a track's first sample (s since a period start, in [0, T)) from the
    data time of one contraction's peak: each pulse of Eq. S6 peaks half a period after its
    period starts (waveforms.GaussianPulseTrain)."""
    return (first_time_s - peak_s + 0.5 * period_s) % period_s


def fit_design(base: SwimmerDesign, track: Track | None, phase_given: bool = False) -> SwimmerDesign:
    """The design a fit runs: for a track, run just long enough to cover the track's span from the
    steady start, with room for the phase (one period if it is given, two if it is fitted: it
    starts half a period in and may move half a period either way) and one record more;
    otherwise as given."""
    if track is None:
        return base
    period = 1.0 / base.muscle_frequency_hz
    room = 1.0 if phase_given else 2.0
    duration = (base.run_steady_start_periods + room) * period + track.span_s + period / base.run_records_per_period
    return base.replace(run_duration_s=check_field("run.duration_s", duration, label="the track's span"))


def check_box(design: SwimmerDesign, frees: list[Free], starts: dict) -> None:
    """The start and every corner of the bounds must give a runnable design (refused before any run)."""
    import itertools

    corners = itertools.product(*[(fr.low, fr.high) for fr in frees]) if len(frees) <= 8 else []
    for values in [tuple(starts[fr.column] for fr in frees), *corners]:
        try:
            check_runnable(design.replace(**{fr.column: v for fr, v in zip(frees, values)}))
        except InputError as exc:
            at = ", ".join(f"{fr.name} = {v!r}" for fr, v in zip(frees, values))
            raise InputError(f"{exc} (at {at}, within the --free bounds)") from None


def _summarise(problem: FitProblem, values, phase, r, j, optimizer, interrupted) -> FitResult:
    frees = problem.frees
    names = [fr.column for fr in frees] + (["drive_phase_s"] if problem.phase_fitted else [])
    best = {fr.column: float(v) for fr, v in zip(frees, values)}
    alignment = None
    if r is None:
        return FitResult(best, {}, np.zeros((0, 0)), names, math.nan, np.zeros(0), [], phase, None, optimizer,
                         interrupted)
    if problem.track is not None:
        _, alignment = align(problem.track.xy_m, problem.model_track(problem.records(values)[0], phase))
        dof = j.shape[1] + 3
        cov, sv = covariance(j, r, dof, sigma_known=False)
    else:
        cov, sv = covariance(j, r, j.shape[1], sigma_known=True)
    se = np.sqrt(np.clip(np.diag(cov), 0, np.inf))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    errors = {name: float(s) for name, s in zip(names, se)}
    unconstrained = [fr.name for fr, s in zip(frees, se) if not (math.isfinite(s) and s <= fr.width)]
    return FitResult(best, errors, corr, names, 0.5 * float(r @ r), r, unconstrained,
                     None if phase is None else float(phase), alignment,
                     {**optimizer, "singular_values_normalised": sv.tolist()}, interrupted)
