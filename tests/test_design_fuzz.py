"""Property-based fuzz of the design file: hundreds of generated TOML files, mostly valid fields
with hostile values mixed in (NaN, inf, integers of 400 digits, markup, wrong types, unknown
sections and keys, nesting). Every one must end as a one-line InputError, or as a batch that is
built and takes its first step (an instability after that step counts as a run that started)."""
from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taichi_rods.errors import InputError, InstabilityError
from taichi_rods.swimmer.design import FIELDS, SECTIONS, SwimmerDesign
from taichi_rods.swimmer.run import SwimmerBatch

pytestmark = pytest.mark.slow  # hundreds of generated designs, each built and stepped

EXAMPLES = 300

hostile = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 5e-324, -0.0, 1e308]),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([10**400, -1, 0, 2**63, 2**64 + 1]),
    st.text(max_size=20),
    st.sampled_from(["[/]", "[blink red]HELLO", "x" * 5000, "", "nan"]),
    st.booleans(),
    st.lists(st.integers(), max_size=3),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


def valid(f):
    if isinstance(f.default, str):
        return st.sampled_from(f.allowed)
    lo, hi = f.allowed
    if isinstance(f.default, int):
        return st.integers(lo, hi)
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def field_value(f):
    # mostly valid, so that many designs get past the loader to the builder and the solver
    good = valid(f)
    if f.name == "run_dt_s":  # 0 picks the stable step; a random one mostly asks for too many steps
        good = st.one_of(st.just(0.0), st.just(0.0), st.just(0.0), good)
    if f.name == "run_duration_s":  # the whole range, but mostly runs a machine could finish
        good = st.one_of(st.floats(1e-6, 10.0), st.floats(1e-6, 10.0), good)
    return st.integers(0, 99).flatmap(lambda i: hostile if i == 0 else good)  # 1 field in 100 hostile


def section(name, extra=False):
    fields = {f.key: field_value(f) for f in FIELDS if f.section == name}
    return st.fixed_dictionaries({"unknown_key": hostile} if extra else {}, optional=fields)


tables = {s: section(s) for s in SECTIONS}


def without(name):
    return {k: v for k, v in tables.items() if k != name}


design_tables = st.fixed_dictionaries({}, optional=tables)
odd_documents = (
    st.fixed_dictionaries({"tail": section("tail", extra=True)}, optional=without("tail")),  # an unknown key
    st.fixed_dictionaries({"tails": section("tail")}, optional=tables),                      # an unknown section
    st.fixed_dictionaries({"tail": hostile}, optional=without("tail")))                      # a section that is a value
# 3 documents in 4 are made of known sections and keys
documents = st.integers(0, 11).flatmap(lambda i: odd_documents[i] if i < len(odd_documents) else design_tables)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)  # JSON's escapes are TOML's
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def toml_text(doc: dict) -> str:
    lines = []
    for name, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{json.dumps(name)}]")
            lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items()]
        else:
            lines.insert(0, f"{json.dumps(name)} = {toml_value(table)}")
    return "\n".join(lines) + "\n"


def outcome(path: Path) -> str:
    """'refused' (a clean one-line InputError) or 'started'; anything else fails the test."""
    try:
        design = SwimmerDesign.from_toml(path)
        batch = SwimmerBatch(design)
    except InputError as exc:
        text = str(exc)
        assert "\n" not in text and 0 < len(text) < 700, text
        return "refused"
    assert batch.n_steps >= 1 and batch.record_every >= 1
    # Verlet runs within its stable step; the implicit integrator has no such bound
    assert 0 < batch.dt_s and (batch.integrator == "implicit" or batch.dt_s <= batch.stable_dt_s)
    try:
        batch.sim.advance(1)
    except InstabilityError:
        pass  # the run started; an instability keeps its records (tests/test_faults.py)
    return "started"


def test_generated_designs_are_refused_cleanly_or_start():
    seen = {"refused": 0, "started": 0}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "design.toml"

        @settings(max_examples=EXAMPLES, deadline=None, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
        @given(documents)
        def check(doc):
            path.write_text(toml_text(doc), encoding="utf-8")
            seen[outcome(path)] += 1

        check()
    assert sum(seen.values()) >= EXAMPLES
    assert seen["refused"] > 30 and seen["started"] > 30, seen  # both ends were exercised
