"""The result format every validation case writes (through validation/case.py's run_case):
`<case>.json` plus CSV tables.

JSON shape::

    {"case", "profile", "passed", "wall_time_s", "created_utc", "notes", "inputs", "provenance",
     "checks": [{"name", "quantity", "unit", "reference", "reference_value",
                 "paper_value", "value", "rel_error", "tolerance", "passed", "metric", "minimum"}],
     "tables": {"<name>": "<file>.csv"}}

`inputs` maps a name to {"value", "unit", "paper_key"} (paper_key: the entry in
taichi_rods/paper/paper_values.toml it corresponds to, or null); `provenance` is
taichi_rods.runtime.provenance.collect().
`rel_error` is the measured relative error of `value` against `reference_value` (`metric`
"relative") unless a check defines its own metric (`metric` "own"; its `quantity` says which);
`passed` is `rel_error <= tolerance`. The report recomputes both (reports/verdict.py).
Three kinds of check, told apart by these fields (reports/bars.py words them):
- against a reference: `reference_value` given, `rel_error` = |value / reference_value - 1|;
- an upper bound: no `reference_value`, `rel_error` = `value` itself, which must stay at or below
  `tolerance` (a ratio "below 0.25", a deviation "within 5%");
- a lower bound: `minimum` given, `tolerance` 0, `rel_error` = how far `value` falls short of it.
Files are written atomically (temporary file, then rename), so a reader never sees half a result.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from taichi_rods.io import strict_json
from taichi_rods.io.atomic import Staged, write_atomic


@dataclass
class Check:
    """One named comparison of a measured value against a reference, with its tolerance."""

    name: str
    quantity: str
    unit: str
    reference: str
    reference_value: float | None
    value: float
    tolerance: float
    paper_value: float | None = None
    rel_error: float | None = None
    passed: bool | None = None
    metric: str | None = None  # "relative": rel_error is |value - reference| / |reference|; "own": the check's
    minimum: float | None = None  # a lower-bound check's bar: it passes when value >= minimum

    def __post_init__(self) -> None:
        if self.metric is None:
            self.metric = "relative" if self.rel_error is None else "own"
        if self.rel_error is None:
            if self.reference_value is None:
                raise ValueError(f"check {self.name!r}: give rel_error or reference_value")
            denom = abs(self.reference_value)
            self.rel_error = abs(self.value - self.reference_value) / denom if denom > 0 else math.inf
        if self.passed is None:
            self.passed = bool(math.isfinite(self.rel_error) and self.rel_error <= self.tolerance)
        self.value = float(self.value)
        self.rel_error = float(self.rel_error)


@dataclass
class CaseResult:
    """Everything one validation case produced."""

    case: str
    profile: str
    checks: list[Check]
    wall_time_s: float
    tables: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    inputs: dict[str, dict] = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    created_utc: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat(timespec="seconds"))

    @property
    def passed(self) -> bool:
        return bool(self.checks) and all(c.passed for c in self.checks)

    def to_dict(self) -> dict:
        return {
            "case": self.case,
            "profile": self.profile,
            "passed": self.passed,
            "wall_time_s": float(self.wall_time_s),
            "created_utc": self.created_utc,
            "notes": list(self.notes),
            "inputs": dict(self.inputs),
            "provenance": dict(self.provenance),
            "checks": [asdict(c) for c in self.checks],
            "tables": dict(self.tables),
        }


def atomic_write_text(path: Path, text: str) -> None:
    """Write UTF-8 text to path atomically (taichi_rods.io.atomic)."""
    write_atomic(path, lambda fh: fh.write(text.encode("utf-8")))


def write_table(out_dir: Path, name: str, frame: pd.DataFrame) -> str:
    """Write one CSV table atomically; returns its file name (relative to out_dir)."""
    filename = f"{name}.csv"
    atomic_write_text(Path(out_dir) / filename, frame.to_csv(index=False))
    return filename


def write_result(out_dir: Path, result: CaseResult, tables: dict[str, pd.DataFrame] | None = None) -> Path:
    """Write the case's tables, then its JSON summary (last, so the JSON only names files that
    exist), staged (taichi_rods.io.atomic.Staged): a write that fails replaces none of them."""
    out_dir = Path(out_dir)
    path = out_dir / f"{result.case}.json"
    with Staged() as staged:
        for name, frame in (tables or {}).items():
            text = frame.to_csv(index=False)
            result.tables[name] = f"{name}.csv"
            staged.write(out_dir / result.tables[name], lambda fh, text=text: fh.write(text.encode("utf-8")))
        doc = strict_json.dumps(result.to_dict(), indent=2)
        staged.write(path, lambda fh: fh.write(doc.encode("utf-8")))
        staged.commit()
    return path


def read_result(path: Path) -> dict:
    """Read one `<case>.json` as a plain dict."""
    with Path(path).open(encoding="utf-8") as fh:
        return json.load(fh)
