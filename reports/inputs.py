"""Section 3: the paper's input values (Table S2 and others) beside the values the runs used."""
from __future__ import annotations

import math

from taichi_rods_validation.paper import load_paper_values

from .fmt import num
from .load import CaseEntry
from .model import Cell, Heading, Para, Table
from .scoreboard import unit_cell
from .units import magnitude, show, title, with_unit


def _used(entries: list[CaseEntry]) -> list[tuple[str, str, dict]]:
    """(case, input name, {"value", "unit", "paper_key"}) for every input every run reports."""
    out = []
    for e in entries:
        inputs = (e.data or {}).get("inputs") or {}
        if isinstance(inputs, dict):
            out += [(e.name, str(k), v if isinstance(v, dict) else {"value": v}) for k, v in inputs.items()]
    return out


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=0.0)
    return a == b


def _match(entry: dict, uses: list[dict]) -> Cell:
    if not uses:
        return Cell("not used")
    if any(u.get("unit") not in (None, entry.get("unit")) for u in uses):
        return Cell("unit differs", "warn")
    if all(_same(u.get("value"), entry.get("value")) for u in uses):
        return Cell("same", "pass")
    return Cell("differs", "warn")


def inputs_section(entries: list[CaseEntry]) -> list:
    paper = load_paper_values().get("inputs", {})
    used = _used(entries)
    rows = []
    for key, entry in paper.items():
        uses = [u for u in used if u[2].get("paper_key") == key]
        text = "\n".join(f"{case}: {with_unit(u.get('value'), u.get('unit'))}" for case, _, u in uses)
        exact = "\n".join(f"{case}: {title(u.get('value'), u.get('unit')) or num(u.get('value'))}"
                          for case, _, u in uses)
        unit = entry.get("unit", "")
        size = magnitude(entry.get("value"))
        rows.append([Cell(key), Cell(entry.get("description", "")), Cell(entry.get("where", "")),
                     Cell(show(entry.get("value"), unit, size=size), title=title(entry.get("value"), unit)),
                     unit_cell(unit, size), Cell(text or "—", title=exact if text else ""),
                     _match(entry, [u for _, _, u in uses])])
    blocks = [
        Heading("Inputs", 1, "inputs", new_page=True),
        Para("The paper's input values, from taichi_rods/paper/paper_values.toml [inputs] (Table S2 and the "
             "other places named under 'where'), beside the values each run says it used for them."),
        Table(["paper key", "description", "where", "paper value", "unit", "used by the runs", "match"], rows,
              "Paper inputs and the runs' values", "inputs"),
    ]
    other = [(c, n, u) for c, n, u in used if u.get("paper_key") not in paper]
    if other:
        blocks.append(Table(
            ["case", "input", "value", "unit", "paper key"],
            [[Cell(c), Cell(n), Cell(show(u.get("value"), u.get("unit"), size=magnitude(u.get("value"))),
                                     title=title(u.get("value"), u.get("unit"))),
              unit_cell(u.get("unit") or "", magnitude(u.get("value"))),
              Cell(u["paper_key"], "warn", "not in paper_values.toml") if u.get("paper_key") else Cell("—")]
             for c, n, u in other],
            "Other inputs the runs used (no paper counterpart)", "inputs"))
    return blocks
