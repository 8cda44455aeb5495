"""Reading a results folder: each `<case>.json` with its status, age and CSV tables."""
from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path

import pandas as pd

from .fmt import parse_utc

EXPECTED_CASES = ("frequency-response", "table-s3")
KNOWN_CASES = (
    "frequency-response", "table-s3", "muscle-leg-deflection", "sperm-collapse",
    "tail-count", "actuation-amplitude", "single-tail-trajectory",
)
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


def _read_case(path: Path) -> CaseEntry:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return CaseEntry(path.stem, "ERROR", path=path, error=f"{path.name}: unreadable JSON ({exc})")
    if not isinstance(data, dict) or not isinstance(data.get("checks", []), list) or "case" not in data:
        return CaseEntry(path.stem, "ERROR", path=path, error=f"{path.name}: not a case result (no 'case' or 'checks')")
    checks = [c for c in data.get("checks") or [] if isinstance(c, dict)]
    passed = data.get("passed")
    if passed is None:
        passed = bool(checks) and all(c.get("passed") is True for c in checks)
    entry = CaseEntry(str(data["case"]), "PASSED" if passed is True else "FAILED", data=data, path=path)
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
    entries = [_read_case(p) for p in paths if p.resolve() not in skipped]
    found = {e.name for e in entries}
    entries += [CaseEntry(name, "MISSING", error=f"no {name}.json in the results folder")
                for name in EXPECTED_CASES if name not in found]
    _mark_stale(entries)
    return sorted(entries, key=_order)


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
        return frames, [f"'tables' is not a mapping: {tables!r}"]
    for name, rel in tables.items():
        path = Path(results_dir) / str(rel)
        try:
            frames[str(name)] = pd.read_csv(path)
        except FileNotFoundError:
            errors.append(f"table '{name}': file not found: {rel}")
        except Exception as exc:  # noqa: BLE001 - any unreadable CSV becomes an error line
            errors.append(f"table '{name}': unreadable CSV {rel} ({type(exc).__name__}: {exc})")
    return frames, errors
