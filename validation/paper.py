"""The paper's numbers, read from the one data file that records where each comes from."""
from __future__ import annotations

import tomllib
from functools import lru_cache
from pathlib import Path

PAPER_VALUES_FILE = Path(__file__).with_name("paper_values.toml")


@lru_cache(maxsize=1)
def load_paper_values() -> dict:
    """All entries, as {"inputs": {key: entry}, "results": {key: entry}}."""
    with PAPER_VALUES_FILE.open("rb") as fh:
        return tomllib.load(fh)


def paper_entry(key: str) -> dict:
    """One entry (value, unit, where, description) by key, from inputs or results."""
    data = load_paper_values()
    for section in ("inputs", "results"):
        if key in data.get(section, {}):
            return data[section][key]
    raise KeyError(f"no paper value named {key!r} in {PAPER_VALUES_FILE.name}")


def paper_value(key: str) -> float:
    """The SI value of one paper entry."""
    return float(paper_entry(key)["value"])
