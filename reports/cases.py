"""Section 2: one part per case, with its figures, its checks and (for table-s3) Table S3."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from . import bars
from .figures import case_figures, cases_without_figures
from .fmt import full, num, seconds, slug
from .load import CaseEntry, read_tables
from .model import Cell, Heading, Para, Table
from .paperref import find_entry
from .scoreboard import check_cells
from .units import column_label, column_unit, magnitude, show, title

PREVIEW_ROWS, PREVIEW_COLS = 8, 8


def preview(name: str, frame: pd.DataFrame) -> Table:
    """The first rows and columns of a table, each column in its display unit (from its name's suffix)."""
    cols = list(frame.columns[:PREVIEW_COLS])
    units = [column_unit(str(c))[1] for c in cols]
    head = frame[cols].head(PREVIEW_ROWS)
    sizes = [magnitude(*(v.item() if hasattr(v, "item") else v for v in head[c])) for c in cols]
    rows = [[_value_cell(v.item() if hasattr(v, "item") else v, unit, size) for v, unit, size in zip(row, units, sizes)]
            for row in head.itertuples(index=False)]
    more = "" if frame.shape[1] <= PREVIEW_COLS else f", first {PREVIEW_COLS} columns shown"
    caption = f"Table '{name}' ({frame.shape[0]} rows x {frame.shape[1]} columns{more}), first rows"
    return Table([column_label(str(c), spaces=False, size=size) for c, size in zip(cols, sizes)], rows, caption,
                 "preview")


def _value_cell(value, unit: str, size: float | None = None) -> Cell:
    return Cell(show(value, unit, size=size), title=title(value, unit)) if unit else Cell(num(value), title=full(value))


def checks_table(entry: CaseEntry) -> Table:
    rows = [[Cell(c.get("name") or "?"), *check_cells(c)] for c in entry.checks]
    return Table(["check", "quantity", "unit", "paper value", "reference value", "ours", *bars.HEADER, "result"],
                 rows, f"Checks of {entry.name}", "checks")


def _s3_column(check: dict) -> str:
    found = find_entry(check)
    key = found[0] if found else check.get("name", "")
    tail = key.lower().removeprefix("re_f").strip("_")
    if tail.startswith("case"):
        return f"Case {tail[4:].strip('_')}"
    return tail.replace("_", " ").capitalize() or key


def table_s3(entry: CaseEntry) -> list:
    """Table S3 reproduced: each re_f check, the paper's Re_f beside ours."""
    checks = [c for c in entry.checks if str(c.get("name", "")).startswith("re_f")]
    if not checks:
        return [Para("No check named re_f* in this result, so Table S3 is not reproduced.", "muted")]
    rows = [[Cell(_s3_column(c)), Cell(c.get("name", "?")), *check_cells(c)[2:]] for c in checks]
    return [Table(["Table S3 column", "check", "paper Re_f", "reference value", "ours Re_f", *bars.HEADER,
                   "result"], rows, "Table S3 reproduced: frequency Reynolds number Re_f",
                  "table-s3")]


def _made_line(data: dict) -> str:
    return (f"Made at {num(data.get('created_utc'))} (UTC) · profile {num(data.get('profile'))} · "
            f"wall time {seconds(data.get('wall_time_s'))}")


def case_section(entry: CaseEntry, results_dir: Path) -> list:
    """The blocks for one case; errors become lines, never exceptions."""
    blocks: list = [Heading(f"{entry.name}: {entry.status}", 2, f"case-{slug(entry.name)}", new_page=True)]
    if entry.data is None:
        return blocks + [Para(f"{entry.status}: {entry.error}", "error")]
    data = entry.data
    blocks.append(Para(_made_line(data)))
    if entry.error:  # verdicts that disagree with the values, the same case in several files
        blocks.append(Para(f"Error: {entry.error}", "error"))
    if entry.stale_note:
        blocks.append(Para(f"Note: {entry.stale_note}.", "note"))
    notes = data.get("notes") or []
    blocks += [Para(f"Note from the run: {n}", "muted") for n in (notes if isinstance(notes, list) else [notes])]
    try:
        frames, errors = read_tables(results_dir, entry)
        blocks += [Para(f"Error: {e}", "error") for e in errors]
        figures, used = case_figures(entry.name, frames)
        blocks += figures
        if entry.name == "table-s3":
            blocks += table_s3(entry)
        blocks.append(checks_table(entry))
        blocks += [preview(n, f) for n, f in frames.items() if n not in used]
    except Exception as exc:  # noqa: BLE001 - one broken case must not stop the report
        blocks.append(Para(f"Error: this section could not be drawn ({type(exc).__name__}: {exc})", "error"))
    return blocks


def cases_section(entries: list[CaseEntry], results_dir: Path) -> list:
    blocks: list = [Heading("Cases", 1, "cases", new_page=True)]
    bare = cases_without_figures()
    if bare:
        blocks.append(Para(f"Note: no figure function is registered for {', '.join(bare)}; "
                           f"{'its' if len(bare) == 1 else 'their'} tables are plotted as they are.", "note"))
    for entry in entries:
        blocks += case_section(entry, results_dir)
    return blocks

