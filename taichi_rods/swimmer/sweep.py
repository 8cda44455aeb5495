"""Sweeps of a swimmer design: a grid of design fields run in batches, resumed by content, and an
optional bounded search for the best point.

- `parse_vary("tail.length_m=0.6e-3:2e-3:8")` reads one axis (`START:STOP:N`, linear, or
  `V1,V2,...`), every value validated as the design loader validates it.
- `grid(base, axes)` is the full product of the axes (the first axis outermost).
- `split_batches(designs)` groups designs that can share one launch (equal SHARED_FIELDS of
  swimmer_run), in order of first appearance; `run_in_batches` runs them and `run_designs`
  returns one summary per design. A batch's time step is its smallest member's, so a point's
  last digits depend on the batch it ran in: the same designs in the same order give the same bits.
  `step_spread` cuts a group further by each member's own time step, so that short tails do not
  hold long ones to their small step: within a spread, or (`"cost"`) where the estimated wall time
  on 2 cores is least, counting that a batch of 8 or more runs in the lane kernel.
- `PointStore` keeps each finished point as DIR/points/<key>.json, the key being the sha256 of the
  point's whole design TOML, so running the same sweep again skips finished points.
- `run_sweep` ties these together and writes sweep.csv, sweep.png, sweep.json (and, with
  `maximize`, optimum.json), atomically and as strict JSON. With `scheduler` (scheduler.py:
  `local:N` or `tcp://HOST:PORT`) each batch is one Dask task, run on a worker by the same
  run_in_batches, and its points are kept here as the task completes: the same files, the same bits.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from .. import strict_json
from ..atomic import write_atomic
from ..errors import InputError, InstabilityError, shown
from ..batch_cost import cheapest_batches
from ..lanes import supports as lane_supports
from ..system import Model
from .build import build
from .design import Field, SwimmerDesign, check_field, field_named
from .run import SHARED_FIELDS, SwimmerBatch, SwimmerRun, batch_key, check_runnable, design_time_step

# measured columns of sweep.csv, beside the varied fields (SI units in the names)
MEASURED = ("sperm_number", "velocity_m_per_s", "frequency_reynolds_number", "head_lateral_amplitude_m")
OUTPUT_NAMES = ("sweep.csv", "sweep.png", "sweep.json", "optimum.json")
ProgressFn = Callable[[float, str], None]


# -- the grid ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Axis:
    """One varied field and its values (already validated and converted to the field's type)."""

    field: Field
    values: tuple
    spec: str

    @property
    def column(self) -> str:
        """The field's name in sweep.csv: its design path with dots as underscores."""
        return self.field.name

    @property
    def continuous(self) -> bool:
        return isinstance(self.field.default, float)


_INT = re.compile(r"[+-]?\d+")


def parse_number(f: Field, text: str, label: str) -> int | float:
    """A number as the loader would read it (an integer literal is an int, anything else a float)."""
    text = text.strip()
    try:
        return int(text) if _INT.fullmatch(text) else float(text)
    except ValueError:
        raise InputError(f"{label}: got {shown(text)}, expected a number; allowed range {f.allowed_text()}") from None


def parse_spec(f: Field, spec: str) -> tuple:
    """The values of `START:STOP:N` (N >= 1 points, linear, both ends included) or `V1,V2,...`
    for field f, each checked as the loader checks it; duplicates are dropped."""
    label = f"--vary {f.toml_name}"
    spec = str(spec).strip()
    if isinstance(f.default, str):
        if ":" in spec:
            raise InputError(f"{label}: a text field takes a list V1,V2,...; allowed: {f.allowed_text()}")
        raw = [v.strip() for v in spec.split(",")]
        if any(not v for v in raw):
            raise InputError(f"{label}: empty value in {shown(spec)}; allowed: {f.allowed_text()}")
        values = [check_field(f.toml_name, v.strip("\"'"), label=label) for v in raw]
    elif ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise InputError(f"{label}: got {shown(spec)}; expected START:STOP:N or V1,V2,...; "
                             f"allowed range {f.allowed_text()}")
        n_text = parts[2].strip()
        if not _INT.fullmatch(n_text) or not 1 <= int(n_text) <= 100000:
            raise InputError(f"{label}: N (the number of points in START:STOP:N) must be an integer in 1..100000, "
                             f"got {shown(n_text)}")
        n = int(n_text)
        start, stop = (check_field(f.toml_name, parse_number(f, p, label), label=label) for p in parts[:2])
        points = np.linspace(start, stop, n) if n > 1 else np.array([start], dtype=float)
        if isinstance(f.default, int):
            if not np.all(points == np.round(points)):
                raise InputError(f"{label}: {start}:{stop}:{n} gives values that are not integers; "
                                 f"allowed: {f.allowed_text()}")
            values = [check_field(f.toml_name, int(round(p)), label=label) for p in points]
        else:
            values = [check_field(f.toml_name, float(p), label=label) for p in points]
    else:
        raw = [v.strip() for v in spec.split(",")]
        if any(not v for v in raw):
            raise InputError(f"{label}: empty value in {shown(spec)}; allowed range {f.allowed_text()}")
        values = [check_field(f.toml_name, parse_number(f, v, label), label=label) for v in raw]
    return tuple(dict.fromkeys(values))


def option_field(option: str, text: str, form: str) -> tuple[Field, str]:
    """The design field and the rest of a command-line value `SECTION.FIELD=REST` (e.g. --vary's),
    errors prefixed by the option and `form` the expected shape."""
    name, eq, rest = str(text).partition("=")
    if not eq:
        raise InputError(f"{option} {shown(text, quote=False)}: expected {form}")
    try:
        return field_named(name.strip()), rest
    except InputError as exc:
        raise InputError(f"{option} {exc}") from None


def parse_vary(text: str) -> Axis:
    """One --vary option: `SECTION.FIELD=SPEC`."""
    f, spec = option_field("--vary", text, "SECTION.FIELD=SPEC, SPEC being START:STOP:N or V1,V2,...")
    return Axis(f, parse_spec(f, spec), spec.strip())


def parse_axes(texts) -> list[Axis]:
    """Every --vary option; a field may be varied once."""
    axes = [parse_vary(t) for t in texts]
    if not axes:
        raise InputError("--vary: give at least one SECTION.FIELD=SPEC")
    seen = set()
    for a in axes:
        if a.field.name in seen:
            raise InputError(f"--vary {a.field.toml_name}: varied twice; give its values once")
        seen.add(a.field.name)
    return axes


@dataclass
class Point:
    """One grid point: the varied values (by column) and the whole design."""

    values: dict
    design: SwimmerDesign

    @property
    def key(self) -> str:
        return point_key(self.design)


def point_key(design: SwimmerDesign) -> str:
    """The content key of a point: sha256 of its whole design TOML."""
    return hashlib.sha256(design.to_toml().encode()).hexdigest()


def grid(base: SwimmerDesign, axes: list[Axis]) -> list[Point]:
    """The full product of the axes on the base design (first axis outermost); each design is
    validated as a whole and checked runnable, so a bad combination is refused before any run."""
    points = []
    for combo in itertools.product(*(a.values for a in axes)):
        values = {a.column: v for a, v in zip(axes, combo)}
        try:
            design = base.replace(**values)
            check_runnable(design)
        except InputError as exc:
            at = ", ".join(f"{a.field.toml_name} = {v!r}" for a, v in zip(axes, combo))
            raise InputError(f"{exc} (at {at})") from None
        points.append(Point(values, design))
    return points


# -- batches ----------------------------------------------------------------------------------------
def split_batches(designs: list[SwimmerDesign], max_size: int | None = None,
                  step_spread: float | str | None = None) -> list[list[int]]:
    """Indices of designs grouped into batches of equal SHARED_FIELDS, in order of first
    appearance (and in their given order within a batch), at most max_size per batch. With
    step_spread, each group is cut further by the time step a member would run at alone
    (design_time_step), since a batch runs at its smallest member's step and a short tail would
    otherwise slow every long one down: a number >= 1 keeps the largest step of a batch within
    step_spread times its smallest; "cost" makes the cuts with the least estimated wall time
    (`batch_cost.batch_cost`). Those batches come largest step first."""
    if step_spread is not None and step_spread != "cost" and not (
            isinstance(step_spread, (int, float)) and math.isfinite(step_spread) and step_spread >= 1.0):
        raise InputError(f"step_spread: {step_spread!r} must be a finite number >= 1 or 'cost'")
    groups: dict[tuple, list[int]] = {}
    for i, d in enumerate(designs):
        groups.setdefault(batch_key(d), []).append(i)
    out = []
    for idx in groups.values():
        if step_spread == "cost":
            out += _by_cost(designs, idx, max_size)
            continue
        for part in ([idx] if step_spread is None else _by_time_step(designs, idx, step_spread)):
            step = max_size or len(part)
            out += [part[k:k + step] for k in range(0, len(part), step)]
    return out


def _by_cost(designs: list[SwimmerDesign], idx: list[int], max_size: int | None) -> list[list[int]]:
    """idx cut into batches of consecutive time steps (largest first) with the least estimated
    wall time (batch_cost.cheapest_batches over each member's steps per simulated second)."""
    steps = [1.0 / design_time_step(designs[i]) for i in idx]
    in_lanes = lane_supports(Model.stack([build(designs[idx[0]])[0]]))
    return [[idx[k] for k in part] for part in cheapest_batches(steps, in_lanes, max_size)]


def _by_time_step(designs: list[SwimmerDesign], idx: list[int], spread: float) -> list[list[int]]:
    """idx cut into runs of similar time step: sorted by step (largest first), a new run starts
    where a step is more than `spread` times smaller than its run's first; each run in given order."""
    dt = {i: design_time_step(designs[i]) for i in idx}
    parts: list[list[int]] = []
    for i in sorted(idx, key=lambda i: -dt[i]):
        if parts and dt[parts[-1][0]] <= spread * dt[i]:
            parts[-1].append(i)
        else:
            parts.append([i])
    return [sorted(p) for p in parts]


@dataclass
class BatchOutcome:
    """One launch: which designs (indices into the list given), the batch, its runs, and whether
    it ran to the end (False: interrupted, or it went unstable and `unstable` says which index).
    `summaries` are the runs' summaries; an outcome that comes back from a Dask worker carries
    only those (batch None, runs empty: see `summaries_only`)."""

    indices: list[int]
    batch: SwimmerBatch | None
    runs: list[SwimmerRun]
    finished: bool
    unstable: int | None = None
    summaries: list[dict] | None = None

    def __post_init__(self):
        if self.summaries is None:
            self.summaries = [r.summary for r in self.runs]

    def summaries_only(self, indices: list[int] | None = None) -> "BatchOutcome":
        """This outcome without its batch and runs (what a worker sends back), its indices mapped
        through `indices` when given (the positions of a batch's designs in a larger list)."""
        at = (lambda i: i) if indices is None else (lambda i: indices[i])
        return BatchOutcome([at(i) for i in self.indices], None, [], self.finished,
                            None if self.unstable is None else at(self.unstable), list(self.summaries))


Measure = Callable[[SwimmerRun], dict]


def measured_results(batch: SwimmerBatch, measure: Measure | None = None) -> list[SwimmerRun]:
    """The batch's runs, each summary extended by measure(run) (e.g. a record the summary does
    not hold, such as the head's track: what a fit compares with an experiment)."""
    runs = batch.results()
    if measure is not None:
        for r in runs:
            r.summary.update(measure(r))
    return runs


def run_in_batches(designs: list[SwimmerDesign], *, progress: ProgressFn | None = None,
                   max_size: int | None = None, one_batch: bool = False, step_spread: float | None = None,
                   retry_unstable: bool = True,
                   on_batch: Callable[[BatchOutcome], None] | None = None, arch: str = "cpu",
                   threads: int | None = None, measure: Measure | None = None) -> list[BatchOutcome]:
    """Run designs in batches (split_batches) and return every launch made. progress(fraction,
    text) covers all designs. Stops after an interrupted batch (Ctrl-C). With retry_unstable, a
    batch in which one design goes unstable is run again without it (the unstable design's
    outcome has finished False and `unstable` set); otherwise InstabilityError propagates.
    one_batch refuses designs that cannot share one launch (their SHARED_FIELDS differ); they
    may still run as several when step_spread (split_batches) cuts them by time step. measure
    (a picklable callable, for Dask) adds what it returns for each run to its summary."""
    if one_batch and len(shapes := split_batches(designs)) > 1:
        raise InputError(f"designs: need {len(shapes)} batches (their {', '.join(SHARED_FIELDS)} differ); "
                         "expected one")
    groups = split_batches(designs, max_size, step_spread)
    total = max(1, len(designs))
    done = 0
    outcomes: list[BatchOutcome] = []
    queue = [(k, g) for k, g in enumerate(groups)]
    while queue:
        k, idx = queue.pop(0)
        batch = SwimmerBatch([designs[i] for i in idx], arch=arch, threads=threads)
        text = f"batch {k + 1}/{len(groups)}, {len(idx)} point(s), " if len(groups) > 1 else ""
        report = None if progress is None else (
            lambda f, t, d0=done, n=len(idx), text=text: progress((d0 + f * n) / total, f"{text}t = {t:.3g} s"))
        try:
            finished = batch.run(progress=report)
        except InstabilityError as exc:
            if not retry_unstable:
                raise
            bad = idx[exc.system]
            outcome = BatchOutcome(idx, batch, measured_results(batch, measure), False, unstable=bad)
            outcomes.append(outcome)
            if on_batch is not None:
                on_batch(outcome)
            rest = [i for i in idx if i != bad]
            done += 1
            if rest:
                queue.insert(0, (k, rest))
            continue
        outcome = BatchOutcome(idx, batch, measured_results(batch, measure), finished)
        outcomes.append(outcome)
        if on_batch is not None:
            on_batch(outcome)
        if not finished:
            break
        done += len(idx)
        if progress is not None and len(groups) > 1:
            progress(done / total, f"batch {k + 1}/{len(groups)}: done")
    return outcomes


def run_designs(designs: list[SwimmerDesign], **kwargs) -> list[dict | None]:
    """One summary per design (None where its batch did not finish), run in batches as
    run_in_batches runs them."""
    out: list[dict | None] = [None] * len(designs)
    for o in run_in_batches(designs, **kwargs):
        for i, s in zip(o.indices, o.summaries):
            if o.finished or i == o.unstable:
                out[i] = s
    return out


# -- finished points on disk ------------------------------------------------------------------------
def status_of(summary: dict) -> str:
    """ok, unstable, or why there is no velocity."""
    if summary.get("unstable"):
        return "unstable"
    if summary.get("velocity_m_per_s") is None:
        return "no velocity: " + str(summary.get("velocity_note", "not measured"))
    return "ok"


class PointStore:
    """Finished points as DIR/points/<key>.json (strict JSON, written atomically)."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder) / "points"

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def load(self, design: SwimmerDesign, needs: tuple[str, ...] = ()) -> dict | None:
        """The stored record of a design's point, or None (also for an unreadable or foreign file,
        or one whose summary lacks any of the keys `needs`)."""
        key = point_key(design)
        try:
            doc = json.loads(self.path(key).read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or doc.get("key") != key or not isinstance(doc.get("summary"), dict):
            return None
        if any(k not in doc["summary"] for k in needs):
            return None
        return doc

    def save(self, design: SwimmerDesign, summary: dict, extra: dict | None = None) -> dict:
        key = point_key(design)
        doc = {"key": key, "status": status_of(summary), "summary": summary, "design": design.to_dict(),
               **(extra or {})}
        text = strict_json.dumps(doc, indent=1)
        write_atomic(self.path(key), lambda fh: fh.write(text.encode()))
        return json.loads(text)


class Interrupted(Exception):
    """Ctrl-C stopped a sweep; what finished is stored."""


class Evaluator:
    """Runs designs through the store: stored points are read back, the rest run in batches and
    stored as their batches finish. Counts the points it ran and the launches it made. With a
    runner (scheduler.DaskRunner) the batches run as its tasks instead of in this process. With
    measure (run_in_batches), a stored point counts as finished only if its summary holds every
    key of `measure.keys`."""

    def __init__(self, store: PointStore, progress: ProgressFn | None = None, max_size: int | None = None,
                 arch: str = "cpu", threads: int | None = None, runner=None, step_spread: float | None = None,
                 measure: Measure | None = None):
        self.store, self.progress, self.max_size, self.step_spread = store, progress, max_size, step_spread
        self.arch, self.threads, self.runner, self.measure = arch, threads, runner, measure
        self.needs = tuple(getattr(measure, "keys", ()))
        self.ran = 0
        self.launches = 0
        self.batches: list[list[str]] = []   # the point keys of each launch made

    def __call__(self, designs: list[SwimmerDesign], extra: Callable[[int], dict] | None = None) -> list[dict | None]:
        """The stored records of the designs (None for any left unfinished by Ctrl-C, after which
        Interrupted is raised)."""
        records = [self.store.load(d, self.needs) for d in designs]
        todo = [i for i, r in enumerate(records) if r is None]
        if not todo:
            return records

        def keep(o: BatchOutcome) -> None:
            self.launches += 1
            self.batches.append([point_key(designs[todo[i]]) for i in o.indices])
            for i, s in zip(o.indices, o.summaries):
                if o.finished or i == o.unstable:
                    j = todo[i]
                    records[j] = self.store.save(designs[j], s, None if extra is None else extra(j))
                    self.ran += 1

        if self.runner is not None:  # raises Interrupted itself, after keeping what finished
            self.runner.run([designs[i] for i in todo], progress=self.progress, max_size=self.max_size,
                            step_spread=self.step_spread, on_batch=keep, arch=self.arch, measure=self.measure)
            return records
        outcomes = run_in_batches([designs[i] for i in todo], progress=self.progress, max_size=self.max_size,
                                  step_spread=self.step_spread, on_batch=keep, arch=self.arch, threads=self.threads,
                                  measure=self.measure)
        if outcomes and not outcomes[-1].finished and outcomes[-1].unstable is None:
            raise Interrupted
        return records


# -- the table, the picture -------------------------------------------------------------------------
def table(points: list[Point], records: list[dict | None], axes: list[Axis]) -> pd.DataFrame:
    """One row per point: the varied fields, the measured columns, status, dt_s and the key."""
    rows = []
    for p, rec in zip(points, records):
        row = dict(p.values)
        s = rec["summary"] if rec else {}
        for c in MEASURED:
            row[c] = s.get(c)
        row["status"] = rec["status"] if rec else "not run"
        row["dt_s"] = s.get("dt_s")
        row["key"] = p.key
        rows.append(row)
    return pd.DataFrame(rows, columns=[a.column for a in axes] + list(MEASURED) + ["status", "dt_s", "key"])


def _label(a: Axis) -> str:
    return a.field.toml_name + (f" ({a.field.unit})" if a.field.unit else "")


def plot(frame: pd.DataFrame, axes: list[Axis], fh) -> None:
    """Velocity against the first varied field, one line per value of the second (per combination
    of the others, if more)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    first, others = axes[0], axes[1:]
    numeric = not isinstance(first.field.default, str)
    groups = frame.groupby([a.column for a in others], sort=False) if others else [((), frame)]
    for key, sub in groups:
        key = key if isinstance(key, tuple) else (key,)
        x = sub[first.column].to_numpy() if numeric else np.array([first.values.index(v) for v in sub[first.column]])
        v = pd.to_numeric(sub["velocity_m_per_s"], errors="coerce").to_numpy(dtype=float) * 1e6
        label = ", ".join(f"{a.field.toml_name} = {k:g}" if isinstance(k, (int, float)) else f"{a.field.toml_name} = {k}"
                          for a, k in zip(others, key)) or None
        ax.plot(x, v, "o-", ms=3, label=label)
    if not numeric:
        ax.set_xticks(range(len(first.values)), [str(v) for v in first.values])
    ax.set_xlabel(_label(first))
    ax.set_ylabel("velocity (um/s)")
    ax.set_title("sweep")
    if others:
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=120)


# -- the search for the best point ------------------------------------------------------------------
GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))


@dataclass
class Optimum:
    column: str
    value: float | None
    fields: dict
    grid_best: dict
    grid_value: float | None
    brackets: dict = field(default_factory=dict)   # column -> {"grid": [lo, hi], "samples": [lo, hi]}
    evaluations: list = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"maximize": self.column, "value": self.value, "fields": self.fields, "bracket": self.brackets,
                "best_grid_point": {"fields": self.grid_best, "value": self.grid_value},
                "evaluations": self.evaluations}


def maximize(points: list[Point], records: list[dict | None], axes: list[Axis], column: str,
             evaluate: Evaluator, *, candidates: int = 4, xatol: float = 0.01, maxiter: int = 12) -> Optimum:
    """Refine the best grid point along each continuous varied field in turn (the others held):
    first `candidates` points spread evenly across the grid bracket (the neighbouring grid values)
    run in one launch, then scipy's bounded scalar search within the narrowed bracket (xatol as a
    fraction of the grid bracket). Returns the best point evaluated, never worse than the grid's."""
    from scipy.optimize import minimize_scalar

    def value_of(rec):
        v = None if rec is None else rec["summary"].get(column)
        return v if isinstance(v, (int, float)) and math.isfinite(v) else None

    scored = [(value_of(r), i) for i, r in enumerate(records) if value_of(r) is not None]
    if not scored:
        return Optimum(column, None, {}, {}, None)
    best_value, best_i = max(scored)
    current = dict(points[best_i].values)
    opt = Optimum(column, best_value, dict(current), dict(current), best_value)
    base = points[best_i].design
    for axis in axes:
        if not axis.continuous or len(axis.values) < 2:
            continue
        vals = sorted(axis.values)
        k = vals.index(current[axis.column])
        lo, hi = vals[max(k - 1, 0)], vals[min(k + 1, len(vals) - 1)]
        samples: dict[float, float | None] = {current[axis.column]: opt.value}
        # the grid's own points on this line (the others at the current values) are known already
        for p, r in zip(points, records):
            if all(p.values[c] == v for c, v in current.items() if c != axis.column) and lo <= p.values[axis.column] <= hi:
                samples.setdefault(p.values[axis.column], value_of(r))

        def design_at(x: float) -> SwimmerDesign:
            return base.replace(**{**current, axis.column: float(x)})

        def run_at(xs: list[float]) -> None:
            xs = [x for x in dict.fromkeys(xs) if x not in samples]
            if not xs:
                return
            recs = evaluate([design_at(x) for x in xs],
                            extra=lambda j: {"refine": {"field": axis.field.toml_name, "value": xs[j]}})
            for x, r in zip(xs, recs):
                samples[x] = value_of(r)
                opt.evaluations.append({"field": axis.field.toml_name, "value": x, column: samples[x],
                                        "launch": evaluate.launches})

        run_at([float(x) for x in np.linspace(lo, hi, candidates + 2)[1:-1]])
        xs = sorted(samples)
        top = max(xs, key=lambda x: -math.inf if samples[x] is None else samples[x])
        j = xs.index(top)
        a, b = xs[max(j - 1, 0)], xs[min(j + 1, len(xs) - 1)]
        if b > a:
            def negative(x: float) -> float:
                run_at([float(x)])
                v = samples[float(x)]
                return math.inf if v is None else -v

            minimize_scalar(negative, bounds=(a, b), method="bounded",
                            options={"xatol": xatol * (hi - lo), "maxiter": maxiter})
        xs = sorted(samples)
        top = max(xs, key=lambda x: -math.inf if samples[x] is None else samples[x])
        j = xs.index(top)
        if samples[top] is not None and samples[top] > opt.value:
            opt.value = samples[top]
            current[axis.column] = top
        opt.brackets[axis.column] = {"grid": [lo, hi], "samples": [xs[max(j - 1, 0)], xs[min(j + 1, len(xs) - 1)]]}
    opt.fields = dict(current)
    return opt


# -- the whole sweep --------------------------------------------------------------------------------
@dataclass
class SweepResult:
    points: list[Point]
    records: list[dict | None]
    frame: pd.DataFrame
    ran: int
    launches: int
    interrupted: bool
    optimum: Optimum | None
    paths: dict


def check_maximize(column: str | None, axes: list[Axis]) -> None:
    if column is not None and column not in MEASURED:
        raise InputError(f"--maximize: got {shown(column)}; allowed: {', '.join(MEASURED)}")


def run_sweep(base: SwimmerDesign, axes: list[Axis], out_dir: str | Path, *, maximize_column: str | None = None,
              progress: ProgressFn | None = None, max_size: int | None = None, step_spread: float | None = None,
              arch: str = "cpu", threads: int | None = None, say: Callable[[str], None] = lambda s: None,
              command: list[str] | None = None, scheduler: str | None = None) -> SweepResult:
    """Run a grid (skipping stored points), optionally refine its best point, and write the
    files. Ctrl-C (KeyboardInterrupt between launches too) still writes the files for what finished.
    scheduler: None runs the batches in this process; `local:N` or `tcp://HOST:PORT` runs each
    batch as a Dask task (scheduler.py), with the same results. max_size and step_spread cut the
    batches (split_batches)."""
    from ..provenance import collect

    check_maximize(maximize_column, axes)
    spec = None
    if scheduler is not None:
        from .scheduler import parse_scheduler

        spec = parse_scheduler(scheduler)
    out = Path(out_dir)
    points = grid(base, axes)
    store = PointStore(out)
    stored = sum(store.load(p.design) is not None for p in points)
    batches = split_batches([p.design for p in points], max_size, step_spread)
    say(f"{len(points)} point(s) in {len(batches)} batch(es); {stored} finished already, "
        f"{len(points) - stored} to run")
    interrupted = False
    optimum = None
    if spec is None:
        connection = nullcontext(None)
    else:
        from .scheduler import DaskRunner

        connection = DaskRunner(spec, threads=threads, say=say)
    with connection as runner:  # a Dask cluster is started (or joined) once there is something to run
        evaluate = Evaluator(store, progress, max_size, arch, threads, runner=runner, step_spread=step_spread)
        try:
            records = evaluate([p.design for p in points])
            if maximize_column is not None:
                optimum = maximize(points, records, axes, maximize_column, evaluate)
        except (Interrupted, KeyboardInterrupt):
            interrupted = True
        used = None if runner is None else runner.describe()  # the scheduler, as provenance records it
    records = [store.load(p.design) for p in points]
    frame = table(points, records, axes)
    paths = {"csv": out / "sweep.csv", "png": out / "sweep.png", "json": out / "sweep.json"}
    csv_text = frame.to_csv(index=False)  # floats as repr: read back to the same bits
    write_atomic(paths["csv"], lambda fh: fh.write(csv_text.encode()))
    write_atomic(paths["png"], lambda fh: plot(frame, axes, fh))
    doc = {"design": base.to_dict(),
           "grid": {"axes": [{"field": a.field.toml_name, "column": a.column, "unit": a.field.unit, "spec": a.spec,
                              "values": list(a.values)} for a in axes],
                    "points": len(points), "order": "product, first axis outermost", "step_spread": step_spread,
                    "batches": [[points[i].key for i in b] for b in batches]},
           "maximize": maximize_column, "interrupted": interrupted,
           "status": frame["status"].value_counts().to_dict(), "ran_this_time": evaluate.ran,
           "launches_this_time": evaluate.launches, "command": command,
           "provenance": {**collect(threads), "scheduler": used}}
    write_atomic(paths["json"], lambda fh: fh.write(strict_json.dumps(doc, indent=2).encode()))
    if optimum is not None:
        paths["optimum"] = out / "optimum.json"
        best = base.replace(**optimum.fields) if optimum.fields else None
        odoc = {**optimum.to_dict(), "interrupted": interrupted,
                "design": None if best is None else best.to_dict(), "provenance": collect(threads)}
        write_atomic(paths["optimum"], lambda fh: fh.write(strict_json.dumps(odoc, indent=2).encode()))
    return SweepResult(points, records, frame, evaluate.ran, evaluate.launches, interrupted, optimum, paths)
