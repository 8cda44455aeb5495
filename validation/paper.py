"""The paper's numbers for the validation cases and the report, by bare key (the entry's name in
either section), read through taichi_rods.paper.values from taichi_rods/paper/paper_values.toml."""
from __future__ import annotations

from taichi_rods.paper import values as paper_values

PAPER_VALUES_FILE = paper_values.PAPER_VALUES_FILE


def load_paper_values() -> dict:
    """All entries, as {"inputs": {key: entry}, "results": {key: entry}}."""
    return paper_values.load()


def paper_section(key: str) -> str:
    """The section ("inputs" or "results") that holds an entry."""
    data = paper_values.load()
    for section in paper_values.SECTIONS:
        if key in data.get(section, {}):
            return section
    raise KeyError(f"no paper value named {key!r} in {PAPER_VALUES_FILE.name}")


def paper_entry(key: str) -> dict:
    """One entry (value, unit, where, description) by key, from inputs or results."""
    return paper_values.entry(f"{paper_section(key)}.{key}")


def paper_value(key: str) -> float:
    """The SI value of one paper entry."""
    return paper_values.value(f"{paper_section(key)}.{key}")
