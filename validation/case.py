"""The one shape every validation case has, and the runner every case runs through.

A case module declares one `Case`, named ``CASE``:

- ``settings``: its settings per profile, ``per_profile(fast={...}, paper={...})``, the same names
  in both (the only place a profile changes anything);
- ``simulate(settings, progress)``: what to simulate; returns the runs, in whatever form the
  case's measuring reads;
- ``measure(settings, runs)``: what to measure; a `Measured` with the case's table (written as
  <case>.csv, its leading columns ``table_columns``), any further tables, and the named values
  the checks and notes read;
- ``checks(settings, measured)``: its checks (`Check`), in the order they are reported;
- ``notes(settings, measured, checks)``: what the run showed, every number in them computed from it;
- ``inputs(settings, measured)``: what it used, ``{name: {"value", "unit", "paper_key"}}``, built
  with `inputs_from` for a swimmer design's fields and `used_input` for anything else.

`run_case` does what is alike for every case: the profile's settings, the timing, the provenance
and writing the result (validation/result.py).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, Callable, Mapping

import pandas as pd

from taichi_rods.runtime import provenance
from taichi_rods.swimmer.design import FIELDS, SwimmerDesign
from taichi_rods_validation.common import ProgressFn, no_progress
from taichi_rods_validation.paper import paper_entry
from taichi_rods_validation.result import CaseResult, Check, write_result

PROFILES = ("fast", "paper")
Settings = Mapping[str, Any]


def per_profile(**settings: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """A case's settings for every profile (keywords fast= and paper=), each naming the same settings."""
    if set(settings) != set(PROFILES):
        raise ValueError(f"settings: got profiles {sorted(settings)}; need exactly {', '.join(PROFILES)}")
    names = {p: set(s) for p, s in settings.items()}
    if len({frozenset(n) for n in names.values()}) != 1:
        raise ValueError(f"settings: the profiles name different settings: {names}")
    return {p: dict(settings[p]) for p in PROFILES}


class Measured(SimpleNamespace):
    """What a case measured: ``table``, its own table (written as <case>.csv), ``more_tables``
    (name -> frame, written as <name>.csv after it, in this order) and any named values, as
    attributes, that its checks and notes read."""

    def __init__(self, table: pd.DataFrame, more_tables: Mapping[str, pd.DataFrame] | None = None, **values: Any):
        super().__init__(table=table, more_tables=dict(more_tables or {}), **values)

    def tables(self, case_name: str) -> dict[str, pd.DataFrame]:
        """Every table by the name it is written under."""
        return {case_name: self.table, **self.more_tables}


@dataclass(frozen=True)
class Case:
    """One validation case: its settings per profile, what it simulates and measures, its checks,
    notes and reported inputs (the module docstring says what each is given and returns)."""

    name: str
    settings: Mapping[str, Settings]
    simulate: Callable[[Settings, ProgressFn], Any]
    measure: Callable[[Settings, Any], Measured]
    checks: Callable[[Settings, Measured], list[Check]]
    notes: Callable[[Settings, Measured, list[Check]], list[str]]
    inputs: Callable[[Settings, Measured], dict[str, dict]]
    table_columns: tuple[str, ...] = ()  # the leading columns of <name>.csv, in order (what readers rely on)

    def settings_for(self, profile: str) -> Settings:
        if profile not in PROFILES:
            raise ValueError(f"profile: got {profile!r}; allowed: {', '.join(PROFILES)}")
        return self.settings[profile]


TIME_STEP_KEYS = ("dt_s", "run_dt_s")  # the settings that hold a case's time step (None or 0: the stable estimate)


def with_time_step(settings: Settings, dt_s: float) -> dict:
    """The settings with every time step (TIME_STEP_KEYS, at any depth) set to dt_s, in s."""
    def walk(value):
        if isinstance(value, Mapping):
            return {k: (dt_s if k in TIME_STEP_KEYS else walk(v)) for k, v in value.items()}
        return value
    return walk(settings)


INTEGRATOR_KEYS = ("integrator", "run_integrator")  # the settings that choose a case's integrator


def with_integrator(settings: Settings, integrator: str) -> dict:
    """The settings with the integrator (INTEGRATOR_KEYS: the case's own and its swimmer
    designs') set: "verlet" or "implicit"."""
    def walk(value, top=False):
        if isinstance(value, Mapping):
            out = {k: (integrator if k in INTEGRATOR_KEYS else walk(v)) for k, v in value.items()}
            if "design" in out and isinstance(out["design"], Mapping):
                out["design"] = {**out["design"], "run_integrator": integrator}
            if top:
                out["integrator"] = integrator
            return out
        return value
    return walk(settings, top=True)


def integrator_of(settings: Settings) -> str:
    """The integrator a case's own simulators use: "verlet" unless --integrator said otherwise."""
    return settings.get("integrator", "verlet")


def run_case(case: Case, profile: str = "fast", out_dir=None, progress: ProgressFn = no_progress,
             dt_s: float | None = None, integrator: str = "verlet") -> CaseResult:
    """Run one case in a profile: simulate, measure, check, note; with out_dir, write
    `<case>.json` and its tables there. dt_s: run at exactly this time step instead of the
    profile's (e.g. the paper's 1e-7 s); a case whose settings name its steps itself (the
    convergence study) keeps them. integrator: the one the case's runs use ("verlet", the
    paper's scheme, or "implicit"); with Verlet, the viscous cases also run the implicit
    integrator on the same inputs and check it against their Verlet runs."""
    settings = case.settings_for(profile)
    if dt_s is not None:
        settings = with_time_step(settings, dt_s)
    settings = with_integrator(settings, integrator)
    wall0 = time.perf_counter()
    runs = case.simulate(settings, progress)
    measured = case.measure(settings, runs)
    checks = case.checks(settings, measured)
    notes = case.notes(settings, measured, checks)
    if dt_s is not None:
        notes = [*notes, f"run at dt = {dt_s:.3g} s (--dt-s) instead of the {profile} profile's time step"]
    if integrator != "verlet":
        notes = [*notes, f"run with the {integrator} integrator (--integrator)"]
    result = CaseResult(case=case.name, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0,
                        notes=notes, inputs=case.inputs(settings, measured), provenance=provenance.collect())
    if out_dir is not None:
        write_result(out_dir, result, measured.tables(case.name))
    return result


# -- reported inputs ------------------------------------------------------------------------------
_FIELDS_BY_NAME = {f.name: f for f in FIELDS}


def used_input(value: Any, unit: str | None = None, paper_key: str | None = None) -> dict:
    """One reported input: the value the run used, its SI unit (by default the paper entry's) and
    the paper_values.toml entry it stands for (None: no paper counterpart). A paper key that is
    not in the file, or whose unit is not the given one, is an error."""
    if paper_key is not None:
        paper_unit = paper_entry(paper_key)["unit"]
        if unit is None:
            unit = paper_unit
        elif unit != paper_unit:
            raise ValueError(f"input for {paper_key!r}: unit {unit!r}, but the paper's is {paper_unit!r}")
    elif unit is None:
        raise ValueError("input: give its unit where it has no paper key")
    return {"value": value, "unit": unit, "paper_key": paper_key}


def inputs_from(design: SwimmerDesign, *fields: str, **fields_with_paper_key: str | None) -> dict[str, dict]:
    """Reported inputs from a SwimmerDesign, by field name: the design's value, the field's SI unit
    ("1" for a count, none for a choice) and the paper entry it stands for: for `fields`, the entry
    the field's default is read from (Field.paper_key, None where it has none); for keywords, the
    entry named (field=key, or field=None for none)."""
    out = {}
    for name in (*fields, *fields_with_paper_key):
        if name not in _FIELDS_BY_NAME:
            raise KeyError(f"inputs_from: {name!r} is not a SwimmerDesign field")
        f = _FIELDS_BY_NAME[name]
        key = fields_with_paper_key[name] if name in fields_with_paper_key else f.paper_key
        unit = None if isinstance(f.default, str) else (f.unit or "1")
        out[name] = used_input(getattr(design, name), unit, key) if unit else \
            {"value": getattr(design, name), "unit": None, "paper_key": key}
    return out
