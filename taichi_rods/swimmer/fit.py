"""Calibrating a design to an experiment: the free design fields that make the model reproduce a
tracked head trajectory, or a set of measured summary observables, by bounded least squares.

- `parse_free("muscle.peak_force_n=2e-6:2e-5")`, `parse_starts`, `parse_target(
  "velocity_m_per_s=8.5e-7+-2e-8")` read the command line, each value checked as the design
  loader checks it; `load_track` reads a track strictly (drift-correct's output or any t, x, y
  CSV with units in the column names) and checks it against the drive period. Everything is
  refused before anything compiles.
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

from .. import strict_json
from ..atomic import write_atomic
from ..errors import InputError, shown
from .design import Field, SwimmerDesign, check_field
from .run import SHARED_FIELDS, SwimmerRun, check_runnable
from .sweep import Evaluator, Interrupted, PointStore, option_field, parse_number, point_key

# summary observables a target may name (SI units in the names), as SwimmerBatch reports them
TARGET_COLUMNS = ("velocity_m_per_s", "forward_velocity_m_per_s", "head_lateral_amplitude_m",
                  "head_yaw_amplitude_rad", "leg_deflection_amplitude_m", "leg_peak_active_deflection_m",
                  "sperm_number", "frequency_reynolds_number")
DEFAULT_RELATIVE_SIGMA = 0.01   # a target given without +-SIGMA: 1% of its value
FD_RELATIVE_STEP = 1e-3         # forward-difference step, relative to the parameter's value
PHASE_STEP = 1e-3               # central-difference step of the phase, in drive periods
PHASE_SCAN = 64                 # phases tried across one period at the start, before the fit
ILL_CONDITIONED = 1e-6          # singular value ratio (columns normalised) below which a direction is unseen
XTOL, FTOL = 1e-4, 1e-6         # least_squares stops at a relative step or a relative cost change below these
TRACK_UNIT_M = 1e-6             # a track's residuals as the optimizer sees them: in um
MIN_PERIODS = 2.0               # a track must span at least this many drive periods
OUTPUT_NAMES = ("fit.json", "fit.csv", "fit.png", "design-fitted.toml")
# run.* set the numerics and the record clock; the SHARED_FIELDS fix a launch's shapes
_NOT_FREE = tuple(n for n in SHARED_FIELDS) + ("run_duration_s", "run_dt_s", "run_steady_start_periods")


class FitError(RuntimeError):
    """The fit cannot go on: a model evaluation gave no value for a target, or went unstable."""


# -- the command line -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Free:
    """One free design field and its bounds (SI, the field's unit)."""

    field: Field
    low: float
    high: float

    @property
    def column(self) -> str:
        return self.field.name

    @property
    def name(self) -> str:
        return self.field.toml_name

    @property
    def width(self) -> float:
        return self.high - self.low


def parse_free(text: str) -> Free:
    """`SECTION.FIELD=LOW:HIGH`: a float field of the design (not one that fixes a launch's shapes
    or the numerics), both bounds within the loader's range, LOW < HIGH."""
    f, spec = option_field("--free", text, "SECTION.FIELD=LOW:HIGH")
    label = f"--free {f.toml_name}"
    if not isinstance(f.default, float):
        kind = "text" if isinstance(f.default, str) else "an integer"
        raise InputError(f"{label}: {kind} field; a free field must be a real number (allowed: {f.allowed_text()})")
    if f.name in _NOT_FREE:
        why = ("it sets the numerics of the run" if f.section == "run"
               else "it fixes the record clock, so designs differing in it cannot share one launch")
        raise InputError(f"{label}: cannot be free: {why}")
    parts = spec.split(":")
    if len(parts) != 2 or not all(p.strip() for p in parts):
        raise InputError(f"{label}: got {shown(spec)}; expected LOW:HIGH in {f.unit or 'its unit'}, "
                         f"within {f.allowed_text()}")
    low, high = (check_field(f.toml_name, float(parse_number(f, p, label)), label=label) for p in parts)
    if not low < high:
        raise InputError(f"{label}: LOW {low!r} must be below HIGH {high!r}")
    return Free(f, low, high)


def parse_frees(texts) -> list[Free]:
    frees = [parse_free(t) for t in texts]
    if not frees:
        raise InputError("--free: give at least one SECTION.FIELD=LOW:HIGH")
    seen = set()
    for fr in frees:
        if fr.column in seen:
            raise InputError(f"--free {fr.name}: given twice; give its bounds once")
        seen.add(fr.column)
    return frees


def parse_starts(texts, frees: list[Free], base: SwimmerDesign) -> dict[str, float]:
    """The start of every free field: `--start SECTION.FIELD=VALUE`, else the design's own value;
    either must lie within the bounds."""
    by_name = {fr.name: fr for fr in frees}
    given: dict[str, float] = {}
    for text in texts:
        f, value = option_field("--start", text, "SECTION.FIELD=VALUE")
        if f.toml_name not in by_name:
            raise InputError(f"--start {f.toml_name}: not a free field (free: {', '.join(by_name)})")
        if f.toml_name in given:
            raise InputError(f"--start {f.toml_name}: given twice")
        label = f"--start {f.toml_name}"
        given[f.toml_name] = check_field(f.toml_name, float(parse_number(f, value, label)), label=label)
    starts = {}
    for fr in frees:
        v = given.get(fr.name, getattr(base, fr.column))
        if not fr.low <= v <= fr.high:
            origin = "--start" if fr.name in given else "the design's value (give --start)"
            raise InputError(f"--start {fr.name}: {v!r} ({origin}) is outside the bounds {fr.low!r}:{fr.high!r}"
                             + (f" {fr.field.unit}" if fr.field.unit else ""))
        starts[fr.column] = v
    return starts


@dataclass(frozen=True)
class Target:
    """A measured summary observable: the model's column should be value, within sigma."""

    column: str
    value: float
    sigma: float
    sigma_given: bool


def parse_target(text: str) -> Target:
    """`COLUMN=VALUE` or `COLUMN=VALUE+-SIGMA` (SI, the column's unit); without SIGMA, 1% of |VALUE|."""
    column, eq, spec = str(text).partition("=")
    column = column.strip()
    if not eq:
        raise InputError(f"--target {shown(text, quote=False)}: expected COLUMN=VALUE[+-SIGMA]")
    if column not in TARGET_COLUMNS:
        raise InputError(f"--target {shown(column, quote=False)}: not a column the swimmer's summary reports; "
                         f"allowed: {', '.join(TARGET_COLUMNS)}")
    value_text, pm, sigma_text = spec.partition("+-")
    try:
        value = float(value_text)
        sigma = float(sigma_text) if pm else abs(value) * DEFAULT_RELATIVE_SIGMA
    except ValueError:
        raise InputError(f"--target {column}: got {shown(spec)}; expected VALUE or VALUE+-SIGMA, numbers") from None
    if not math.isfinite(value):
        raise InputError(f"--target {column}: VALUE must be finite, got {value!r}")
    if not (math.isfinite(sigma) and sigma > 0):
        raise InputError(f"--target {column}: SIGMA must be a finite number > 0, got {sigma!r}"
                         + ("" if pm else " (1% of VALUE; give +-SIGMA)"))
    return Target(column, value, sigma, bool(pm))


def parse_targets(texts) -> list[Target]:
    targets = [parse_target(t) for t in texts]
    seen = set()
    for t in targets:
        if t.column in seen:
            raise InputError(f"--target {t.column}: given twice")
        seen.add(t.column)
    return targets


# -- the track ------------------------------------------------------------------------------------
@dataclass
class Track:
    """A tracked head trajectory, SI: times (N,) strictly increasing, in-plane positions (N, 2)."""

    times_s: np.ndarray
    xy_m: np.ndarray
    source: str | None = None

    @property
    def span_s(self) -> float:
        return float(self.times_s[-1] - self.times_s[0])


def load_track(path: str | Path, period_s: float, window: tuple[float, float] | None = None) -> Track:
    """Read a track strictly (tracking.drift_correction.read_track, strict) and keep the samples in
    window (data seconds; default all). It must span at least MIN_PERIODS drive periods, with at
    least 4 samples per period."""
    from ..tracking.drift_correction import read_track

    frame = read_track(path, strict=True)
    t = frame["time_s"].to_numpy(dtype=float)
    xy = frame[["x_m", "y_m"]].to_numpy(dtype=float)
    if window is not None:
        keep = (t >= window[0]) & (t <= window[1])
        t, xy = t[keep], xy[keep]
    what = f"track file {path}" + ("" if window is None else f", window {window[0]:g}:{window[1]:g} s")
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    need = MIN_PERIODS * period_s
    if span < need * (1 - 1e-9) or len(t) < 4 * MIN_PERIODS:
        raise InputError(f"{what}: time: {len(t)} sample(s) over {span:.4g} s, {span / period_s:.3g} drive "
                         f"period(s) of muscle.frequency_hz = {1 / period_s:g} Hz; a fit needs at least "
                         f"{MIN_PERIODS:g} periods ({need:.4g} s) with 4 samples or more per period")
    if len(t) < 4 * span / period_s:
        raise InputError(f"{what}: time: {len(t)} samples over {span / period_s:.3g} drive periods; a fit needs "
                         "at least 4 samples per period")
    return Track(t, xy, str(path))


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

    from ..provenance import collect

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


# -- the files ------------------------------------------------------------------------------------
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
