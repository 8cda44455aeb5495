"""Fig. 3D, Fig. S4 and Movie S5: the double-tail swimmer against the same scaffold with one tail.

Reduced model, the reference tail (1 mm x 10 um x 100 um). Bar (from the issue): the double tail
is at least 5x faster (the paper: about an order of magnitude). The single tail's head swings
across its path; its amplitude is reported (the paper shows it, with no number).
"""
from __future__ import annotations

import time

import pandas as pd

from taichi_rods import provenance
from validation.common import check_profile, no_progress
from validation.paper import paper_entry, paper_value
from validation.result import CaseResult, write_result
from validation.swimmer_common import at_least, reference_design, run_batch, um

CASE = "tail-count"
MIN_RATIO = 5.0


def run(profile: str = "fast", out_dir=None, progress=no_progress) -> CaseResult:
    check_profile(profile)
    wall0 = time.perf_counter()
    rows, summaries = [], {}
    for k, (name, count) in enumerate((("double tail", 2), ("single tail", 1))):
        batch, (r,) = run_batch([reference_design(profile, swimmer_tail_count=count)], progress, 0.5 * k,
                                0.5 * (k + 1), name)
        s = r.summary
        summaries[name] = s
        rows.append({"design": name, "velocity_m_per_s": s["velocity_m_per_s"],
                     "head_lateral_amplitude_m": s["head_lateral_amplitude_m"],
                     "forward_velocity_m_per_s": s["forward_velocity_m_per_s"], "sperm_number": s["sperm_number"]})
    ratio = summaries["double tail"]["velocity_m_per_s"] / summaries["single tail"]["velocity_m_per_s"]
    checks = [at_least("double_over_single_velocity", "double-tail over single-tail velocity (bar: at least 5)",
                       f"paper: about an order of magnitude, {paper_entry('tail_count_speed_ratio')['where']}",
                       paper_value("tail_count_speed_ratio"), ratio, MIN_RATIO,
                       paper_value=paper_value("tail_count_speed_ratio"))]
    single = summaries["single tail"]
    notes = [f"Double tail {um(summaries['double tail']['velocity_m_per_s'])}/s, single tail "
             f"{um(single['velocity_m_per_s'])}/s: ratio {ratio:.1f} (paper: about 10).",
             f"Single tail: head swings {um(single['head_lateral_amplitude_m'])} across its path per contraction "
             f"(double tail: {um(summaries['double tail']['head_lateral_amplitude_m'])}).",
             "The ratio check passes when the ratio is at least 5; its rel. error is how far below 5 it falls."]
    result = CaseResult(case=CASE, profile=profile, checks=checks, wall_time_s=time.perf_counter() - wall0,
                        notes=notes, inputs={"tail_length": {"value": 1.0e-3, "unit": "m", "paper_key": None},
                                             "tail_thickness": {"value": 10e-6, "unit": "m", "paper_key": "tail_thickness"}},
                        provenance=provenance.collect())
    if out_dir is not None:
        write_result(out_dir, result, {CASE: pd.DataFrame(rows)})
    return result
