"""Finding which paper_values.toml entry a check's paper value is, and where in the paper it is."""
from __future__ import annotations

import math

from taichi_rods_validation.paper import load_paper_values


def paper_entries() -> dict[str, dict]:
    """All inputs and results entries by key."""
    data = load_paper_values()
    return {**data.get("inputs", {}), **data.get("results", {})}


def _tokens(text: str) -> set[str]:
    return set(str(text).lower().replace("-", "_").split("_")) - {""}


def find_entry(check: dict) -> tuple[str, dict] | None:
    """The entry a check refers to: by its paper_key or name, else by an equal value (closest name)."""
    entries = paper_entries()
    for key in (check.get("paper_key"), check.get("name")):
        if isinstance(key, str) and key in entries:
            return key, entries[key]
    value = check.get("paper_value")
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return None
    same = [(k, e) for k, e in entries.items()
            if isinstance(e.get("value"), (int, float)) and math.isclose(float(e["value"]), value, rel_tol=1e-9)]
    if not same:
        return None
    name = _tokens(check.get("name", ""))
    return max(same, key=lambda item: len(_tokens(item[0]) & name))


def paper_note(check: dict) -> tuple[str, str]:
    """(where, status) for a check's paper value: its location, and 'warn' if the data file disagrees."""
    value = check.get("paper_value")
    if value is None:
        return "", ""
    found = find_entry(check)
    if found is None:
        return "not in paper_values.toml", "warn"
    key, entry = found
    where = f"{entry.get('where', '?')} [{key}]"
    if isinstance(value, (int, float)) and not math.isclose(float(entry["value"]), value, rel_tol=1e-9):
        return f"{where}; data file says {entry['value']:g}", "warn"
    return where, ""
