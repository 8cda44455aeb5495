"""Sweeps of a swimmer design: a grid of design fields run in batches, resumed by content, and an
optional bounded search for the best point.

- `parse_vary("tail.length_m=0.6e-3:2e-3:8")` reads one axis (`START:STOP:N`, linear, or
  `V1,V2,...`), every value validated as the design loader validates it.
- `grid(base, axes)` is the full product of the axes (the first axis outermost); `iter_grid`
  gives it a point at a time, after `count_points` has refused a grid of more than MAX_POINTS.
- `split_batches(designs)` groups designs that can share one launch (equal batch_key of
  swimmer/run.py), in order of first appearance; `run_in_batches` runs them and `run_designs`
  returns one summary per design. Points that ask for different run.duration_s or run.dt_s
  never share a batch. With run.dt_s = 0 (automatic) a batch's time step is its smallest member's
  stable one, so a point's last digits depend on the batch it ran in: the same designs in the same
  order give the same bits.
  `step_spread` cuts a group further by each member's own time step, so that short tails do not
  hold long ones to their small step: within a spread, or (`"cost"`) where the estimated wall time
  on 2 cores is least, counting that a batch of 8 or more runs in the lane kernel.
- `PointStore` keeps each finished point as DIR/points/<key>.json, the key being the sha256 of the
  point's whole design TOML, so running the same sweep again skips finished points.
- `run_sweep` ties these together, CHUNK_POINTS points at a time, and writes sweep.csv,
  sweep.png, sweep.json (and, with `maximize`, optimum.json), staged and as strict JSON. With
  `scheduler` (scheduler.py: `local:N` or `tcp://HOST:PORT`) each batch is one Dask task, run on
  a worker by the same run_in_batches, and its points are kept here as the task completes: the
  same files, the same bits.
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
from typing import Callable, Iterator

import numpy as np
import pandas as pd

from ..io import strict_json
from ..io.atomic import Staged, write_atomic
from ..errors import InputError, InstabilityError, shown
from ..runtime.interrupts import DeferredInterrupt, take_deferred
from ..solver.batch_cost import cheapest_batches
from ..solver.lanes import supports as lane_supports
from ..model.system import Model
from .build import build
from .design import Field, SwimmerDesign, check_field, field_named
from .run import SHARED_FIELDS, SwimmerBatch, SwimmerRun, batch_key, check_runnable, design_time_step

# measured columns of sweep.csv, beside the varied fields (SI units in the names)
MEASURED = ("sperm_number", "velocity_m_per_s", "frequency_reynolds_number", "head_lateral_amplitude_m")
OUTPUT_NAMES = ("sweep.csv", "sweep.png", "sweep.json", "optimum.json")
MAX_POINTS = 10_000  # points one sweep may have: at a few seconds each, days of 2 cores already
CHUNK_POINTS = 256   # points built, batched and run at a time; only their rows are kept after
COLUMNS_RAN = ("simulated_time_s", "dt_s")  # what each point actually ran, in sweep.csv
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


def count_points(axes: list[Axis]) -> int:
    """The number of grid points, refused above MAX_POINTS before any is built."""
    n = math.prod(len(a.values) for a in axes)
    if n > MAX_POINTS:
        sizes = " x ".join(f"{len(a.values)} {a.field.toml_name}" for a in axes)
        raise InputError(f"--vary: the grid has {n:,} points ({sizes}); allowed at most {MAX_POINTS:,} points per "
                         "sweep: use fewer values, or split the sweep")
    return n


def iter_grid(base: SwimmerDesign, axes: list[Axis]) -> Iterator[Point]:
    """The points of the full product of the axes on the base design (first axis outermost), one
    at a time; each design is validated as a whole and checked runnable (InputError naming the
    point otherwise). The grid's size is checked first (count_points)."""
    count_points(axes)
    for combo in itertools.product(*(a.values for a in axes)):
        values = {a.column: v for a, v in zip(axes, combo)}
        try:
            design = base.replace(**values)
            check_runnable(design)
        except InputError as exc:
            at = ", ".join(f"{a.field.toml_name} = {v!r}" for a, v in zip(axes, combo))
            raise InputError(f"{exc} (at {at})") from None
        yield Point(values, design)


def grid(base: SwimmerDesign, axes: list[Axis]) -> list[Point]:
    """Every point of iter_grid, in a list; a bad combination is refused before any run."""
    return list(iter_grid(base, axes))


def check_grid(base: SwimmerDesign, axes: list[Axis]) -> int:
    """Validate every point (iter_grid) without keeping them; the number of points."""
    return sum(1 for _ in iter_grid(base, axes))


def chunks(points: Iterator[Point], size: int) -> Iterator[list[Point]]:
    """points in lists of at most size."""
    while chunk := list(itertools.islice(points, size)):
        yield chunk


# -- batches ----------------------------------------------------------------------------------------
def split_batches(designs: list[SwimmerDesign], max_size: int | None = None,
                  step_spread: float | str | None = None) -> list[list[int]]:
    """Indices of designs grouped into batches of equal batch_key (SHARED_FIELDS and RUN_FIELDS),
    in order of first appearance (and in their given order within a batch), at most max_size per
    batch. With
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
    outcome has finished False and `unstable` set); otherwise InstabilityError propagates. A
    stop signal that came in a batch's last launch, which it let finish, raises
    KeyboardInterrupt after on_batch has had that batch. one_batch refuses designs that cannot
    share one launch (their SHARED_FIELDS differ); they may still run as several when step_spread
    (split_batches) cuts them by time step. measure (a picklable callable, for Dask) adds what it
    returns for each run to its summary."""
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
        if take_deferred():  # Ctrl-C or SIGTERM came in the batch's last launch: it is kept
            raise KeyboardInterrupt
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
def rows(points: list[Point], records: list[dict | None]) -> list[dict]:
    """sweep.csv's rows of these points: the varied fields, the measured columns, status, the
    simulated time and time step each ran, and the key."""
    out = []
    for p, rec in zip(points, records):
        row = dict(p.values)
        s = rec["summary"] if rec else {}
        for c in MEASURED:
            row[c] = s.get(c)
        row["status"] = rec["status"] if rec else "not run"
        for c in COLUMNS_RAN:
            row[c] = s.get(c)
        row["key"] = p.key
        out.append(row)
    return out


def frame_of(row_list: list[dict], axes: list[Axis]) -> pd.DataFrame:
    """sweep.csv's table of these rows."""
    return pd.DataFrame(row_list, columns=[a.column for a in axes] + list(MEASURED) + ["status", *COLUMNS_RAN, "key"])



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


def maximize(base: SwimmerDesign, grid_values: list[tuple[dict, float | None]], axes: list[Axis], column: str,
             evaluate: Evaluator, *, candidates: int = 4, xatol: float = 0.01, rounds: int = 8,
             say: Callable[[str], None] = lambda s: None) -> Optimum:
    """Refine the best grid point along each continuous varied field in turn (the others held).
    grid_values: each grid point's varied values and its `column` (None where not measured).
    Each round runs `candidates` (at least 4) points spread evenly across the current bracket
    (first the neighbouring grid values) in one launch, then narrows the bracket to the best
    sample's neighbours, until it is narrower than xatol of the grid bracket or after `rounds`
    rounds. Returns the best point evaluated, never worse than the grid's."""
    if candidates < 4:
        raise InputError(f"candidates: got {candidates}; allowed: at least 4 per launch")

    def value_of(rec):
        v = None if rec is None else rec["summary"].get(column)
        return v if isinstance(v, (int, float)) and math.isfinite(v) else None

    scored = [(v, i) for i, (_, v) in enumerate(grid_values) if v is not None]
    if not scored:
        return Optimum(column, None, {}, {}, None)
    best_value, best_i = max(scored)
    current = dict(grid_values[best_i][0])
    opt = Optimum(column, best_value, dict(current), dict(current), best_value)
    launch = 0
    for axis in axes:
        if not axis.continuous or len(axis.values) < 2:
            continue
        vals = sorted(axis.values)
        k = vals.index(current[axis.column])
        lo, hi = vals[max(k - 1, 0)], vals[min(k + 1, len(vals) - 1)]
        samples: dict[float, float | None] = {current[axis.column]: opt.value}
        # the grid's own points on this line (the others at the current values) are known already
        for values, v in grid_values:
            if all(values[c] == x for c, x in current.items() if c != axis.column) and lo <= values[axis.column] <= hi:
                samples.setdefault(values[axis.column], v)

        def run_at(xs: list[float]) -> None:
            nonlocal launch
            xs = [x for x in dict.fromkeys(xs) if x not in samples]
            if not xs:
                return
            launch += 1
            say(f"refining {axis.field.toml_name}: launch {launch}, {len(xs)} point(s) in "
                f"{min(xs):.6g}..{max(xs):.6g}")
            recs = evaluate([base.replace(**{**current, axis.column: float(x)}) for x in xs],
                            extra=lambda j: {"refine": {"field": axis.field.toml_name, "value": xs[j]}})
            for x, r in zip(xs, recs):
                samples[x] = value_of(r)
                opt.evaluations.append({"field": axis.field.toml_name, "value": x, column: samples[x],
                                        "launch": evaluate.launches})

        def best_bracket() -> tuple[float, float, float]:
            xs = sorted(samples)
            top = max(xs, key=lambda x: -math.inf if samples[x] is None else samples[x])
            j = xs.index(top)
            return top, xs[max(j - 1, 0)], xs[min(j + 1, len(xs) - 1)]

        def fresh(a: float, b: float) -> list[float]:
            """At least `candidates` points evenly inside (a, b) that were not sampled yet."""
            for n in range(candidates, 4 * candidates):
                xs = [float(x) for x in np.linspace(a, b, n + 2)[1:-1] if float(x) not in samples]
                if len(xs) >= candidates:
                    return xs
            return xs

        a, b = lo, hi
        for _ in range(rounds):
            if not b - a > xatol * (hi - lo):
                break
            run_at(fresh(a, b))
            _, a, b = best_bracket()
        top, a, b = best_bracket()
        if samples[top] is not None and samples[top] > opt.value:
            opt.value = samples[top]
            current[axis.column] = top
        opt.brackets[axis.column] = {"grid": [lo, hi], "samples": [a, b]}
    opt.fields = dict(current)
    return opt


# -- the whole sweep --------------------------------------------------------------------------------
@dataclass
class SweepResult:
    n_points: int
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
    files. The grid is counted first (count_points), then built, batched and run CHUNK_POINTS
    points at a time: only each point's row of sweep.csv is kept. The files are written as soon
    as the grid is done, and again after the refinement (`maximize`, with optimum.json).
    Ctrl-C or SIGTERM (KeyboardInterrupt between launches too) still writes the files for what
    finished. scheduler: None runs the batches in this process; `local:N` or `tcp://HOST:PORT`
    runs each batch as a Dask task (scheduler.py), with the same results. max_size and
    step_spread cut the batches (split_batches)."""
    check_maximize(maximize_column, axes)
    spec = None
    if scheduler is not None:
        from .scheduler import parse_scheduler

        spec = parse_scheduler(scheduler)
    out = Path(out_dir)
    n_points = count_points(axes)
    store = PointStore(out)
    say(f"{n_points} point(s), run {CHUNK_POINTS} at a time" if n_points > CHUNK_POINTS else f"{n_points} point(s)")
    interrupted = False
    optimum = None
    row_list: list[dict] = []
    grid_values: list[tuple[dict, float | None]] = []  # what the refinement needs of each point
    batches: list[list[str]] = []
    if spec is None:
        connection = nullcontext(None)
    else:
        from .scheduler import DaskRunner

        connection = DaskRunner(spec, threads=threads, say=say)
    with connection as runner:  # a Dask cluster is started (or joined) once there is something to run
        evaluate = Evaluator(store, None, max_size, arch, threads, runner=runner, step_spread=step_spread)
        used = lambda: None if runner is None else runner.describe()  # the scheduler, as provenance records it
        write = lambda: _write_files(out, base, axes, frame_of(row_list, axes), n_points, batches, maximize_column,
                                     interrupted, evaluate, command, threads, used(), step_spread, optimum)
        try:
            for chunk in chunks(iter_grid(base, axes), CHUNK_POINTS):
                designs = [p.design for p in chunk]
                stored = sum(store.load(d) is not None for d in designs)
                parts = split_batches(designs, max_size, step_spread)
                batches += [[chunk[i].key for i in b] for b in parts]
                say(f"points {len(row_list) + 1}..{len(row_list) + len(chunk)}: {len(parts)} batch(es); "
                    f"{stored} finished already, {len(chunk) - stored} to run")
                evaluate.progress = None if progress is None else (
                    lambda f, text, d0=len(row_list), n=len(chunk): progress((d0 + f * n) / n_points, text))
                try:
                    records = evaluate(designs)
                finally:  # what finished of an interrupted chunk is kept too
                    records = [store.load(d) for d in designs]
                    row_list += rows(chunk, records)
                    grid_values += [(dict(p.values), _value(r, maximize_column)) for p, r in zip(chunk, records)]
            if maximize_column is not None:
                write()  # the grid's files before the refinement
                evaluate.progress = None if progress is None else (lambda f, text: progress(f, f"refining: {text}"))
                optimum = maximize(base, grid_values, axes, maximize_column, evaluate, say=say)
        except (Interrupted, KeyboardInterrupt):
            interrupted = True
        except InputError:  # a batch refused (its step above its estimate, records beyond memory)
            interrupted = True
            write()  # what finished before it is kept and listed
            raise
        paths = write()
    return SweepResult(n_points, frame_of(row_list, axes), evaluate.ran, evaluate.launches, interrupted, optimum,
                       paths)


def _value(record: dict | None, column: str | None) -> float | None:
    v = None if record is None or column is None else record["summary"].get(column)
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None


def _write_files(out: Path, base: SwimmerDesign, axes: list[Axis], frame: pd.DataFrame, n_points: int,
                 batches: list[list[str]], maximize_column: str | None, interrupted: bool, evaluate: Evaluator,
                 command: list[str] | None, threads: int | None, scheduler_used, step_spread,
                 optimum: Optimum | None) -> dict:
    """sweep.csv, sweep.png, sweep.json (and optimum.json), staged: the earlier files stay whole
    unless every new one is written."""
    from ..runtime.provenance import collect

    paths = {"csv": out / "sweep.csv", "png": out / "sweep.png", "json": out / "sweep.json"}
    csv_text = frame.to_csv(index=False)  # floats as repr: read back to the same bits
    doc = {"design": base.to_dict(),
           "grid": {"axes": [{"field": a.field.toml_name, "column": a.column, "unit": a.field.unit, "spec": a.spec,
                              "values": list(a.values)} for a in axes],
                    "points": n_points, "points_listed": len(frame), "order": "product, first axis outermost",
                    "step_spread": step_spread, "batches": batches},
           "maximize": maximize_column, "interrupted": interrupted,
           "status": frame["status"].value_counts().to_dict(), "ran_this_time": evaluate.ran,
           "launches_this_time": evaluate.launches, "command": command,
           "provenance": {**collect(threads), "scheduler": scheduler_used}}
    with DeferredInterrupt() as late, Staged() as staged:  # a signal waits until the files are whole
        staged.write(paths["csv"], lambda fh: fh.write(csv_text.encode()))
        staged.write(paths["png"], lambda fh: plot(frame, axes, fh))
        staged.write(paths["json"], lambda fh: fh.write(strict_json.dumps(doc, indent=2).encode()))
        if optimum is not None:
            paths["optimum"] = out / "optimum.json"
            best = base.replace(**optimum.fields) if optimum.fields else None
            odoc = {**optimum.to_dict(), "interrupted": interrupted,
                    "design": None if best is None else best.to_dict(), "provenance": collect(threads)}
            staged.write(paths["optimum"], lambda fh: fh.write(strict_json.dumps(odoc, indent=2).encode()))
        staged.commit()
    if late.requested:
        raise KeyboardInterrupt  # the run ends as Ctrl-C or SIGTERM asked, its files written
    return paths
