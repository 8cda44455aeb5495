"""Each check's verdict, recomputed from what it measured rather than read from its `passed`
flag: a results file may be stale, hand-edited or crafted. A check passes when its error is
finite and within its tolerance; the error is |value - reference| / |reference| when the check
measures a plain relative error (its `metric` is "relative", or, in files written before checks
named their metric, when that is what its rel_error is), else the check's own metric in
`rel_error` (its `quantity` says which). A stored flag or error that disagrees is an error of
the check, shown in the report."""
from __future__ import annotations

import math

REL_TOL = 1e-9  # how closely a stored rel_error must match the one recomputed


def _number(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def relative_error(value: float, reference: float) -> float:
    return abs(value - reference) / abs(reference) if reference != 0 else math.inf


def judge(check: dict) -> dict:
    """A copy of check with `passed` recomputed, `stored_passed` the flag as found, and
    `verdict_error` saying what disagrees or cannot be judged ("" if nothing)."""
    out = dict(check)
    problems = []
    value, reference = _number(check.get("value")), _number(check.get("reference_value"))
    tolerance, stored_rel = _number(check.get("tolerance")), _number(check.get("rel_error"))
    metric = check.get("metric")
    if tolerance is None or not math.isfinite(tolerance) or tolerance < 0:
        problems.append(f"tolerance {check.get('tolerance')!r:.40} is not a finite number >= 0")
    if value is None:
        problems.append(f"value {check.get('value')!r:.40} is not a number")
    relative = value is not None and reference is not None and (
        metric == "relative" or (metric is None and (stored_rel is None or math.isclose(
            stored_rel, relative_error(value, reference), rel_tol=REL_TOL, abs_tol=1e-300))))
    if relative:
        rel = relative_error(value, reference)
        if stored_rel is not None and not math.isclose(stored_rel, rel, rel_tol=REL_TOL, abs_tol=1e-300):
            problems.append(f"stored rel_error {stored_rel:.4g} disagrees with value and reference ({rel:.4g})")
    elif metric == "relative":
        rel = math.nan
        problems.append("a relative error needs a numeric value and reference_value")
    else:
        rel = math.nan if stored_rel is None else stored_rel
        if stored_rel is None:
            problems.append("no rel_error for a check with its own metric")
    passed = bool(not problems and math.isfinite(rel) and rel <= tolerance)
    stored = check.get("passed")
    if not problems and stored is not passed:
        problems.append(f"stored 'passed': {stored!r:.20} disagrees with rel_error {rel:.4g} against tolerance "
                        f"{tolerance:.4g}")
    out.update(passed=passed, rel_error=rel if math.isfinite(rel) else stored_rel, stored_passed=stored,
               verdict_error="; ".join(problems))
    return out
