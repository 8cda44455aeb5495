"""The paper's numbers (Aydin et al., PNAS 2019, supplementary information), from the one data
file beside this module, paper_values.toml, that records each with its SI unit and where in the
paper it is. The swimmer design's defaults, the validation cases and the benchmarks all read it.

Keys are dotted: ``value("inputs.muscle_peak_force")`` is the [inputs.muscle_peak_force] entry's
value; ``entry(...)`` gives the whole entry (value, unit, where, description).
"""
from __future__ import annotations

import tomllib
from functools import lru_cache
from pathlib import Path

PAPER_VALUES_FILE = Path(__file__).with_name("paper_values.toml")
SECTIONS = ("inputs", "results")


@lru_cache(maxsize=1)
def load() -> dict:
    """All entries, as {"inputs": {key: entry}, "results": {key: entry}} (read once)."""
    with PAPER_VALUES_FILE.open("rb") as fh:
        return tomllib.load(fh)


def entry(dotted_key: str) -> dict:
    """One entry by its dotted key, "<section>.<key>" (e.g. "inputs.tail_width")."""
    section, _, key = dotted_key.partition(".")
    try:
        return load()[section][key]
    except KeyError:
        raise KeyError(f"no paper value named {dotted_key!r} in {PAPER_VALUES_FILE.name} "
                       f"(keys are <section>.<key>, sections: {', '.join(SECTIONS)})") from None


def value(dotted_key: str) -> float:
    """The SI value of one entry by its dotted key, as a float."""
    return float(entry(dotted_key)["value"])
