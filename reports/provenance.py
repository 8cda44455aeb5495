"""Section 5: where each result came from: commit, tree state, versions, machine, threads, date."""
from __future__ import annotations

from .fmt import DASH, num, seconds
from .load import CaseEntry
from .model import Cell, Heading, Para, Table
from .scoreboard import status_cell


def _prov(entry: CaseEntry) -> dict:
    prov = (entry.data or {}).get("provenance")
    return prov if isinstance(prov, dict) else {}


def _packages(entry: CaseEntry) -> dict:
    packages = _prov(entry).get("packages")
    return packages if isinstance(packages, dict) else {}


def _dirty(value) -> Cell:
    if value is None:
        return Cell(DASH)
    return Cell("dirty", "warn", "uncommitted changes") if value else Cell("clean")


def provenance_section(entries: list[CaseEntry]) -> list:
    present = [e for e in entries if e.data is not None]
    blocks: list = [Heading("Provenance", 1, "provenance", new_page=True)]
    if not present:
        return blocks + [Para("No readable case result, so no provenance to show.", "muted")]
    run_rows, machine_rows = [], []
    for e in present:
        p, d = _prov(e), e.data
        commit = p.get("git_commit")
        run_rows.append([Cell(e.name), status_cell(e.status), Cell(num(d.get("profile"))),
                         Cell(seconds(d.get("wall_time_s"))), Cell(num(d.get("created_utc"))),
                         Cell(commit[:12] if isinstance(commit, str) else DASH, title=commit or ""),
                         _dirty(p.get("git_dirty")), Cell(num(p.get("threads"))), Cell(num(p.get("date_utc")))])
        machine_rows.append([Cell(e.name), Cell(num(p.get("python"))), Cell(num(p.get("cpu"))),
                             Cell(num(p.get("cpu_count"))), Cell(num(p.get("platform")))])
    blocks.append(Table(["case", "status", "profile", "wall time", "created (UTC)", "git commit", "tree",
                         "threads", "provenance date (UTC)"], run_rows, "Runs", "provenance"))
    blocks.append(Table(["case", "python", "CPU", "CPU count", "platform"], machine_rows, "Machines",
                        "provenance"))
    packages: list[str] = []
    for e in present:
        packages += [k for k in _packages(e) if k not in packages]
    if packages:
        rows = [[Cell(name), *[Cell(num(_packages(e).get(name))) for e in present]]
                for name in packages]
        blocks.append(Table(["package", *[e.name for e in present]], rows, "Package versions (— = not installed)",
                            "provenance"))
    return blocks
