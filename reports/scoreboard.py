"""Section 1: every case's status and every check, failures first."""
from __future__ import annotations

from .fmt import DASH, full, num, seconds
from .load import CaseEntry
from .model import Cell, Heading, Para, Table
from .paperref import paper_note
from . import bars
from .units import display_unit, magnitude, show, title

STATUS_STYLE = {"PASSED": "pass", "FAILED": "fail", "MISSING": "missing", "ERROR": "error"}
HEADER = ["case", "check", "quantity", "unit", "paper value", "reference value", "ours", *bars.HEADER, "result"]


def status_cell(status: str, sub: str = "") -> Cell:
    return Cell(status, STATUS_STYLE.get(status, ""), sub)


def unit_cell(unit, size: float | None = None) -> Cell:
    """The display unit (its prefix picked by `size`, units.display_unit); the files' SI unit in its
    title where the two differ."""
    shown = display_unit(unit, size)[0]
    return Cell(shown, title=f"in the result files: {unit}" if unit and shown != unit else "")


def check_cells(check: dict) -> list[Cell]:
    """The cells from 'quantity' to 'result' for one check: values in the unit the paper's reader
    thinks in (the unit column says which), the SI value at full precision in each one's title."""
    where, where_status = paper_note(check)
    ok = check.get("passed") is True
    wrong = check.get("verdict_error") or ""
    pv, rv, v = check.get("paper_value"), check.get("reference_value"), check.get("value")
    unit = check.get("unit") or ""
    size = magnitude(pv, rv, v)
    return [
        Cell(check.get("quantity") or ""), unit_cell(unit, size),
        Cell(show(pv, unit, size=size), where_status, where, title(pv, unit)),
        Cell(show(rv, unit, size=size), "", check.get("reference", "") or "", title(rv, unit)),
        Cell(show(v, unit, size=size), "", "", title(v, unit)),
        Cell(bars.measured(check), "", "", full(check.get("rel_error"))),
        Cell(bars.bar(check), "", "", full(check.get("tolerance"))),
        Cell("ERROR", "error", wrong) if wrong else Cell("PASS" if ok else "FAIL", "pass" if ok else "fail"),
    ]


def _rows(entries: list[CaseEntry]) -> list[list[Cell]]:
    keyed = []
    for order, entry in enumerate(entries):
        if entry.data is None or not entry.checks:
            label = "(no checks)" if entry.data else "(no result)"
            blanks = [Cell(DASH) for _ in range(6)]
            keyed.append(((0, order, 0), [Cell(entry.name), Cell(label), Cell(entry.error or DASH), *blanks,
                                          status_cell(entry.status)]))
            continue
        for i, check in enumerate(entry.checks):
            cells = [Cell(entry.name), Cell(check.get("name", "?")), *check_cells(check)]
            keyed.append(((1 if cells[-1].status in ("fail", "error") else 2, order, i), cells))
    return [cells for _, cells in sorted(keyed, key=lambda item: item[0])]


def summary_line(entries: list[CaseEntry]) -> str:
    counts = {s: sum(e.status == s for e in entries) for s in STATUS_STYLE}
    checks = [c for e in entries for c in e.checks]
    passed = sum(c.get("passed") is True for c in checks)
    cases = ", ".join(f"{n} {s.lower()}" for s, n in counts.items() if n)
    return f"{len(entries)} cases ({cases}); {len(checks)} checks, {passed} pass, {len(checks) - passed} fail."


def case_table(entries: list[CaseEntry]) -> Table:
    rows = []
    for e in entries:
        data = e.data or {}
        n = len(e.checks)
        ok = sum(c.get("passed") is True for c in e.checks)
        rows.append([Cell(e.name), status_cell(e.status), Cell(f"{ok}/{n}" if e.data else DASH),
                     Cell(num(data.get("created_utc"))), Cell(num(data.get("profile"))),
                     Cell(seconds(data.get("wall_time_s"))), Cell(e.stale_note or e.error, "warn" if
                                                                 e.stale_note else "")])
    return Table(["case", "status", "checks passed", "created (UTC)", "profile", "wall time", "note"], rows,
                 "Cases", "cases")


def scoreboard_section(entries: list[CaseEntry]) -> list:
    return [
        Heading("Scoreboard", 1, "scoreboard"),
        Para(summary_line(entries)),
        case_table(entries),
        Table(HEADER, _rows(entries), "Every check, failures first", "scoreboard"),
        Para("Under each paper value: where it is in the paper [its key in taichi_rods/paper/paper_values.toml]; "
             "under each reference value: what the reference is. 'compared' is the number held to the 'bar': "
             "the relative error against the reference ('within 5%'), or the value itself against a bound "
             "('at most 0.25', 'at least 5'). Values are shown in the units a reader of the paper thinks in "
             "(µm/s, µm, Hz, mPa s; forces in pN, nN or µN by their size); the result files hold SI values, "
             "which the HTML page shows at full precision when the pointer rests on a value.", "muted"),
    ]
