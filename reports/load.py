"""Reading a results folder: each `<case>.json` with its status, age and CSV tables."""
from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path, PurePath

import pandas as pd

from taichi_rods.errors import shown
from taichi_rods_validation.catalog import CASES

from .fmt import parse_utc
from .verdict import judge

KNOWN_CASES = tuple(CASES)
EXPECTED_CASES = KNOWN_CASES  # each one absent is listed as MISSING, so a crashed case cannot vanish
STALE_AFTER = timedelta(days=1)


@dataclass
class CaseEntry:
    """One case as found (or not) in the results folder; status is PASSED, FAILED, MISSING or ERROR."""

    name: str
    status: str
    data: dict | None = None
    path: Path | None = None
    error: str = ""
    created: datetime | None = None
    stale_note: str = ""

    @property
    def checks(self) -> list[dict]:
        checks = (self.data or {}).get("checks") or []
        return [c for c in checks if isinstance(c, dict)]


def inside(results_dir: Path, name) -> Path:
    """The plain file `name` (relative, no '..') of results_dir, which after resolving links is
    still inside results_dir; else ValueError saying why. The report reads nothing else, so a
    crafted results folder cannot pull other files (/proc/self/environ, ../../etc) into it."""
    rel = PurePath(str(name))
    if not rel.parts or rel.is_absolute() or rel.anchor or ".." in rel.parts:
        raise ValueError("not a path inside the results folder")
    root = Path(results_dir).resolve()
    real = (root / rel).resolve()
    if root not in real.parents:
        raise ValueError("leads out of the results folder")
    if not real.is_file():
        raise FileNotFoundError("file not found" if not real.exists() else "not a plain file")
    return real


def read_json(path: Path):
    """Parsed JSON; ValueError for unreadable text, bad JSON or nesting too deep to parse."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except RecursionError:
        raise ValueError("nested too deeply") from None
    except UnicodeDecodeError as exc:
        raise ValueError(str(exc)) from None


def _read_case(results_dir: Path, path: Path) -> CaseEntry:
    try:
        data = read_json(inside(results_dir, path.name))
    except (OSError, ValueError) as exc:
        return CaseEntry(path.stem, "ERROR", path=path, error=f"{path.name}: unreadable JSON ({exc})")
    if not isinstance(data, dict) or not isinstance(data.get("checks", []), list) or "case" not in data:
        return CaseEntry(path.stem, "ERROR", path=path, error=f"{path.name}: not a case result (no 'case' or 'checks')")
    checks = [judge(c) for c in data.get("checks") or [] if isinstance(c, dict)]
    data = {**data, "checks": checks}
    passed = bool(checks) and all(c["passed"] for c in checks)
    problems = [f"check '{shown(c.get('name', '?'), quote=False)}': {c['verdict_error']}" for c in checks
                if c["verdict_error"]]
    stored = data.get("passed")
    if stored is not None and stored is not passed:
        problems.append(f"stored 'passed': {shown(stored)} disagrees with its checks ({sum(c['passed'] for c in checks)}"
                        f"/{len(checks)} pass)")
    status = "ERROR" if problems else "PASSED" if passed else "FAILED"
    entry = CaseEntry(shown(data["case"], quote=False), status, data=data, path=path, error="; ".join(problems))
    entry.created = parse_utc(data.get("created_utc"))
    return entry


def _order(entry: CaseEntry) -> tuple:
    known = entry.name in KNOWN_CASES
    return (0 if known else 1, KNOWN_CASES.index(entry.name) if known else 0, entry.name)


def load_results(results_dir: Path, skip: tuple[Path, ...] = ()) -> list[CaseEntry]:
    """Every case JSON in results_dir, plus a MISSING entry for each expected case not found."""
    results_dir = Path(results_dir)
    skipped = {p.resolve() for p in skip}
    paths = sorted(results_dir.glob("*.json")) if results_dir.is_dir() else []
    read = [_read_case(results_dir, p) for p in paths if p.resolve() not in skipped]
    entries = one_per_case(read)
    found = {e.name for e in entries}
    misnamed = {e.path.stem: e for e in read if e.path is not None and e.data is not None and e.path.stem != e.name}
    entries += [CaseEntry(name, "MISSING", error=(f"{misnamed[name].path.name} holds case {misnamed[name].name}, "
                                                  f"not {name}: no result of {name} in the results folder"
                                                  if name in misnamed else f"no {name}.json in the results folder"))
                for name in EXPECTED_CASES if name not in found]
    _mark_stale(entries)
    return sorted(entries, key=_order)


def one_per_case(entries: list[CaseEntry]) -> list[CaseEntry]:
    """One entry per case name, the name read from each file's content: files that hold the same
    case are one ERROR entry naming them all (a conflict), unless they hold the same result."""
    by_name: dict[str, list[CaseEntry]] = {}
    for e in entries:
        by_name.setdefault(e.name, []).append(e)
    out = []
    for name, same in by_name.items():
        first = same[0]
        if len(same) > 1:
            files = ", ".join(e.path.name for e in same if e.path is not None)
            if all(e.data is not None and e.data == first.data for e in same):
                first.error = "; ".join(filter(None, [first.error, f"the same result is in {files}"]))
            else:
                first = CaseEntry(name, "ERROR", path=first.path,
                                  error=f"conflict: {len(same)} files hold different results of case {name}: {files}")
        out.append(first)
    return out


def _mark_stale(entries: list[CaseEntry]) -> None:
    dated = [e.created for e in entries if e.created]
    if not dated:
        return
    newest = max(dated)
    for e in entries:
        if e.created and newest - e.created > STALE_AFTER:
            e.stale_note = (f"made at {e.created.isoformat()}, more than a day before the newest result "
                            f"({newest.isoformat()})")


def read_tables(results_dir: Path, entry: CaseEntry) -> tuple[dict[str, pd.DataFrame], list[str]]:
    """The case's CSV tables by name, and an error line for each one that could not be read."""
    frames: dict[str, pd.DataFrame] = {}
    errors: list[str] = []
    tables = (entry.data or {}).get("tables") or {}
    if not isinstance(tables, dict):
        return frames, [f"'tables' is not a mapping: {shown(tables)}"]
    for name, rel in tables.items():
        name, shown_rel = shown(name, quote=False), shown(rel, quote=False)
        try:
            path = inside(results_dir, rel)
        except FileNotFoundError as exc:
            errors.append(f"table '{name}': {exc}: {shown_rel}")
            continue
        except (OSError, ValueError) as exc:
            errors.append(f"table '{name}': refused, {exc}: {shown_rel}")
            continue
        try:
            frames[name] = pd.read_csv(path)
        except Exception as exc:  # noqa: BLE001 - any unreadable CSV becomes an error line
            errors.append(f"table '{name}': unreadable CSV {shown_rel} ({type(exc).__name__}: {exc})")
    return frames, errors
