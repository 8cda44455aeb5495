"""Each check's verdict, recomputed from what it measured rather than read from its `passed`
flag: a results file may be stale, hand-edited or crafted. A check passes when its error is
finite and within its tolerance; the error is |value - reference| / |reference| when the check
measures a plain relative error (its `metric` is "relative", or, in files written before checks
named their metric, when that is what its rel_error is), else the check's own metric in
`rel_error` (its `quantity` says which). A stored flag or error that disagrees is an error of
the check, shown in the report."""
from __future__ import annotations

import math

from taichi_rods.errors import shown

REL_TOL = 1e-9  # how closely a stored rel_error must match the one recomputed


def _number(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def relative_error(value: float, reference: float) -> float:
    return abs(value - reference) / abs(reference) if reference != 0 else math.inf


def judge(check: dict) -> dict:
    """A copy of check with `passed` recomputed, `stored_passed` the flag as found, and
    `verdict_error` saying what disagrees ("" if nothing). A check that cannot be judged (no
    number for its value or error) fails; that is an error only where it claims to pass."""
    out = dict(check)
    problems = []
    value, reference = _number(check.get("value")), _number(check.get("reference_value"))
    tolerance, stored_rel = _number(check.get("tolerance")), _number(check.get("rel_error"))
    metric = check.get("metric")
    if tolerance is None or not math.isfinite(tolerance) or tolerance < 0:
        problems.append(f"tolerance {shown(check.get('tolerance'), 40)} is not a finite number >= 0")
    relative = value is not None and reference is not None and (
        metric == "relative" or (metric is None and (stored_rel is None or _close(stored_rel, value, reference))))
    if relative:
        rel = relative_error(value, reference)
        if stored_rel is not None and not _close(stored_rel, value, reference):
            problems.append(f"stored rel_error {stored_rel:.4g} disagrees with value and reference ({rel:.4g})")
    elif metric == "relative" or stored_rel is None or (metric != "own" and reference is not None and value is None):
        rel = math.nan  # nothing to judge by: a failed measurement
    else:
        rel = stored_rel  # the check's own metric
    passed = bool(not problems and math.isfinite(rel) and rel <= tolerance)
    stored = check.get("passed")
    if not problems and stored is not passed:
        against = f"rel_error {rel:.4g} against tolerance {tolerance:.4g}" if math.isfinite(rel) else \
            "no measured error to judge by"
        problems.append(f"stored 'passed': {shown(stored, 20)} disagrees with {against}")
    out.update(passed=passed, rel_error=rel if math.isfinite(rel) else stored_rel, stored_passed=stored,
               verdict_error="; ".join(problems))
    return out


def _close(stored_rel: float, value: float, reference: float) -> bool:
    return math.isclose(stored_rel, relative_error(value, reference), rel_tol=REL_TOL, abs_tol=1e-300)
