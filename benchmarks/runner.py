"""`taichi-rods bench`: throughput of taichi_rods and PyElastica on the same workloads, one run.

For each thread count, each workload is timed in our code and then in PyElastica, side by side,
so a change in machine load hits both. A timing is: build, one 1-step launch (compile_s: kernel
compilation or offline-cache load on the first workload after each Taichi init; numba
compilation or cache load in PyElastica), calibration/warm-up, then at least 5 timed repeats of
K steps; the reported rate is the median. Ours advances K steps in one kernel launch
(`Simulator.advance`, no records); PyElastica calls its own PositionVerlet stepper K times.

One JSON file (written atomically) holds the rows, the ratios, the FLOP limit, the projection of
the paper's 35 s run, the tip agreement and what was skipped; a table is printed.
"""
from __future__ import annotations

import math
import os
import resource
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taichi_rods.runtime import interrupts
from taichi_rods.io import strict_json
from taichi_rods.io.atomic import write_atomic
from taichi_rods.runtime.threads import check_threads
from taichi_rods.errors import InputError

from . import flops, pyelastica_processes
from . import workloads as W

OURS, THEIRS = "taichi_rods", "pyelastica"
AGREEMENT_TOLERANCE = 1e-6
MIN_REPEATS = 5

# the bars: (name, workload, n_elements, batch, threads, minimum ratio ours / PyElastica)
BARS = (
    ("batch of 16 tails", W.BATCH, 50, 16, 2, 10.0),
    ("single tail", W.SINGLE_TAIL, 50, 1, 2, 8.0),
    ("single 1000-element rod", W.RESOLUTION, 1000, 1, 2, 4.0),
)
PEAK_BAR = ("batch of 16 tails", "batch_16", 0.15)  # the fraction of the 2-thread FP64 FMA peak it must reach
# lanes over the per-system kernel on the same 2 threads: a batch of 8 runs as two groups of 4 lanes,
# one per core (lanes.width_for)
LANE_BAR = ("8 full swimmers", W.FULL_SWIMMER_BATCH, 2, 2.0)


@dataclass(frozen=True)
class Plan:
    """How long and how often to time."""

    repeats: int           # timed repeats (median reported)
    warmup_launches: int   # untimed launches of K steps after the first one
    target_s: float        # wall time aimed at per timed repeat (calibrated workloads)
    fixed_steps: int       # K for workloads timed with the same steps in both codes
    probe_s: float         # calibration stops once a probe launch takes this long
    fma_seconds: float
    fma_repeats: int


FULL = Plan(repeats=7, warmup_launches=1, target_s=0.4, fixed_steps=40_000, probe_s=0.05,
            fma_seconds=0.5, fma_repeats=5)
QUICK = Plan(repeats=2, warmup_launches=1, target_s=0.04, fixed_steps=3_000, probe_s=0.01,
             fma_seconds=0.1, fma_repeats=2)


# -- memory -----------------------------------------------------------------------------------
def reset_peak_rss() -> bool:
    """Reset the kernel's peak-RSS mark (VmHWM) of this process; False where not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def peak_rss_mb() -> float:
    """Peak resident set of this process in MiB: VmHWM (since the last reset) or ru_maxrss."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _thread_ticks() -> dict[str, int]:
    """utime + stime ticks of each thread of this process (Linux), for the busy-thread count."""
    out = {}
    try:
        for tid in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            out[tid] = int(fields[11]) + int(fields[12])
    except OSError:
        pass
    return out


# -- one code on one workload -----------------------------------------------------------------
class OursCase:
    """taichi_rods on a workload: `first()` (1-step launch), `step(k)` (one launch), `tip_m()`."""

    code = OURS

    def __init__(self, w: W.Workload, arch: str, threads: int):
        from taichi_rods.solver.simulator import Simulator

        t0 = time.perf_counter()
        self.workload = w
        use_lanes = None if w.kernel is None else w.kernel == "lanes"
        self.sim = Simulator(W.taichi_model(w), w.dt_s, arch=arch, threads=threads, use_lanes=use_lanes)
        self.build_s = time.perf_counter() - t0
        self.steps = 0

    def step(self, n_steps: int) -> None:
        self.sim.advance(int(n_steps))
        self.steps += int(n_steps)

    def tip_m(self) -> np.ndarray:
        return np.array(self.sim.state.x[0, -1], dtype=float)


class PyElasticaCase:
    """The same workload in PyElastica (mm/g/s inside, metres out)."""

    code = THEIRS

    def __init__(self, w: W.Workload, arch: str, threads: int):
        self.workload = w
        self.run = W.pyelastica_run(w)
        self.build_s = self.run.build_s
        self.steps = 0

    def step(self, n_steps: int) -> None:
        self.run.step(int(n_steps))
        self.steps += int(n_steps)

    def tip_m(self) -> np.ndarray:
        return self.run.tip_m()


def set_numba_threads(threads: int) -> int | None:
    """numba's thread count for PyElastica (capped at NUMBA_NUM_THREADS); None without numba."""
    try:
        import numba

        n = max(1, min(int(threads), int(numba.config.NUMBA_NUM_THREADS)))
        numba.set_num_threads(n)
        return n
    except Exception:  # noqa: BLE001 - numba missing or refusing: PyElastica is serial anyway
        return None


def _timed(case, n_steps: int) -> tuple[float, float]:
    c0, t0 = time.process_time(), time.perf_counter()
    case.step(n_steps)
    return time.perf_counter() - t0, time.process_time() - c0


def calibrate(case, plan: Plan) -> int:
    """K steps per repeat so one repeat takes about plan.target_s (probe launches warm up too)."""
    k = 8
    while True:
        wall, _ = _timed(case, k)
        if wall >= plan.probe_s or k >= 1 << 26:
            break
        k *= 4 if wall < plan.probe_s / 8 else 2
    return int(max(1, min(1 << 28, round(k * plan.target_s / max(wall, 1e-9)))))


def measure(case_cls, w: W.Workload, arch: str, threads: int, plan: Plan) -> tuple[dict, object]:
    """Time one code on one workload. Returns the JSON row and the case (for its tip)."""
    tracked = reset_peak_rss()
    case = case_cls(w, arch, threads)
    t0 = time.perf_counter()
    case.step(1)
    compile_s = time.perf_counter() - t0
    k = plan.fixed_steps if w.fixed_steps else calibrate(case, plan)
    for _ in range(plan.warmup_launches):
        case.step(k)
    walls, cpus, busy_counts = [], [], []
    for _ in range(max(plan.repeats, 1)):
        ticks0 = _thread_ticks()
        wall, cpu = _timed(case, k)
        ticks1 = _thread_ticks()
        walls.append(wall)
        cpus.append(cpu)
        # threads that ran at least a fifth of this repeat's wall time (clock ticks of 10 ms)
        need = 0.2 * wall * os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 1
        used = [ticks1[t] - ticks0.get(t, 0) for t in ticks1]
        busy_counts.append(sum(1 for u in used if u > 0 and u >= need))
    med = float(np.median(walls))
    busy = int(np.median(busy_counts)) if busy_counts else None
    steps_per_s = k / med
    row = {
        "workload": w.workload, "code": case.code, "n_elements": w.n_elements, "batch": w.batch,
        "arch": arch if case.code == OURS else "cpu", "threads": threads,
        "steps_per_s": steps_per_s, "element_steps_per_s": steps_per_s * w.element_count,
        "compile_s": compile_s, "peak_rss_mb": peak_rss_mb(),
        "dt_s": w.dt_s, "sbt": bool(w.viscosity_pa_s), "swimmer_model": w.swimmer_model,
        "steps_per_repeat": k, "repeats": len(walls),
        "wall_s_median": med, "wall_s_min": float(min(walls)), "wall_s_max": float(max(walls)),
        "spread": float((max(walls) - min(walls)) / med),
        "cpu_s_per_wall_s": float(np.sum(cpus) / np.sum(walls)),
        "busy_threads": busy, "build_s": case.build_s, "total_steps": case.steps,
        "peak_rss_scope": "this measurement (VmHWM reset before it)" if tracked else "process peak so far (ru_maxrss)",
    }
    if case.code == OURS:
        row["parts_per_system"] = case.sim.parts  # threads sharing one system (taichi_rods/solver/partition.py)
        row["layout"] = case.sim.layout  # the kernel loop's layout (taichi_rods/solver/layout.py)
        row["kernel"] = "lanes" if case.sim.uses_lanes else "per system"  # taichi_rods/solver/lanes.py or kernels.py
        row["lane_width"] = case.sim.lane_width  # systems per vector in lanes (lanes.width_for), null per system
        # flops counted from the stages this kernel ran on this workload's model (flops.py)
        row["flops_per_element_step"] = flops.flops_per_element_step(case.sim.model, row["kernel"])
        row["gflop_per_s"] = row["element_steps_per_s"] * row["flops_per_element_step"] / 1e9
    return row, case


# -- derived sections -------------------------------------------------------------------------
MATCH = ("workload", "n_elements", "batch", "threads")


def pyelastica_at_its_best(rows: list[dict], ours: dict) -> dict | None:
    """PyElastica's row to compare `ours` with, as its users would run the same work on as many
    cores: a batch's row at that core count (t processes of one thread), a single system's fastest
    row at any thread count up to it (its 2 numba threads are slower than 1)."""
    same = [r for r in rows if r["code"] == THEIRS and all(r[k] == ours[k] for k in MATCH if k != "threads")]
    if ours["batch"] > 1:
        return next((r for r in same if r["threads"] == ours["threads"]), None)
    fewer = [r for r in same if r["threads"] <= ours["threads"]]
    return max(fewer, key=lambda r: r["element_steps_per_s"], default=None)


def ratios(rows: list[dict]) -> list[dict]:
    """ours / PyElastica element-steps/s for each (workload, n_elements, batch, threads), against
    PyElastica at its best on those cores. Kept lean (the rates are in `results`) so the report's
    key/value table of this list stays printable."""
    out = []
    for ours in (r for r in rows if r["code"] == OURS):
        theirs = pyelastica_at_its_best(rows, ours)
        if theirs is not None:
            out.append({**{k: ours[k] for k in MATCH}, "arch": ours["arch"],
                        "pyelastica_threads": theirs["threads"], "pyelastica_processes": theirs.get("processes", 1),
                        "ratio": ours["element_steps_per_s"] / theirs["element_steps_per_s"]})
    return out


def _find(rows: list[dict], **key) -> dict | None:
    for r in rows:
        if all(r.get(k) == v for k, v in key.items()):
            return r
    return None


def bars(ratio_rows: list[dict], agreement: dict, threads: list[int], limit: dict,
         rows: list[dict] | None = None) -> list[dict]:
    out = []
    for name, workload, n, b, t, need in BARS:
        t_used = t if t in threads else max(threads)
        r = _find(ratio_rows, workload=workload, n_elements=n, batch=b, threads=t_used)
        out.append({"bar": f"{name}: element-steps/s >= {need:g}x PyElastica's at {t} threads",
                    "threads_used": t_used, "required_ratio": need,
                    "measured_ratio": None if r is None else r["ratio"],
                    "pass": None if r is None else bool(r["ratio"] >= need)})
    name, key, need = PEAK_BAR
    got = limit.get(f"fraction_{key}")  # None where the peak is not measured (a GPU run)
    counted = bool(limit.get("flops", {}).get("count_matches_kernel_source"))  # a stale count proves nothing
    out.append({"bar": f"{name}: >= {need:.0%} of the measured 2-thread FP64 FMA peak",
                "threads_used": limit.get(f"fraction_{key}_threads"), "required_ratio": None,
                "required_fraction": need, "measured": got, "count_matches_kernel_source": counted,
                "pass": None if got is None else bool(got >= need and counted)})
    name, workload, t, need = LANE_BAR
    t_used = t if t in threads else max(threads)
    lane, scalar = (_find(rows or [], workload=workload, threads=t_used, kernel=k) for k in W.KERNELS)
    got = None if lane is None or scalar is None else lane["element_steps_per_s"] / scalar["element_steps_per_s"]
    out.append({"bar": f"{name}: lane kernel >= {need:g}x the per-system kernel at {t} threads",
                "threads_used": t_used, "required_ratio": need, "measured_ratio": got,
                "pass": None if got is None else bool(got >= need)})
    out.append({"bar": f"tip agreement with PyElastica <= {AGREEMENT_TOLERANCE:g} of the deflection",
                "required_ratio": None, "measured": agreement.get("max_relative_difference"),
                "pass": agreement.get("pass")})
    return out


def limit_section(rows: list[dict], peaks: dict[int, dict], arch: str) -> dict:
    tail = W.workloads(quick=True)[0]  # the single 50-element tail, clamped and loaded
    out = {"flops": flops.breakdown(W.taichi_model(tail), "per system", f"{tail.workload} n{tail.n_elements}"),
           "flops_per_element_step_by_row": {
               f"{r['workload']} n{r['n_elements']} b{r['batch']} {r['kernel']}": r["flops_per_element_step"]
               for r in rows if r["code"] == OURS and r.get("flops_per_element_step") is not None},
           "fp64_peak": {str(t): p for t, p in peaks.items()},
           "achieved": {}}
    if arch != "cpu":
        out["note"] = "the FP64 peak is measured on the CPU only; no fraction for arch " + arch
        return out
    achieved = []
    for r in rows:
        if r["code"] != OURS or r["threads"] not in peaks or r["gflop_per_s"] is None:
            continue
        peak = peaks[r["threads"]]["gflop_per_s"]
        one_core = peaks[min(peaks)]["gflop_per_s"] / min(peaks) if peaks else None
        a = {"gflop_per_s": r["gflop_per_s"], "fraction_of_peak": r["gflop_per_s"] / peak,
             "fraction_of_one_core_peak": r["gflop_per_s"] / one_core if one_core else None,
             "busy_threads": r["busy_threads"]}
        achieved.append((r, a))
        # keyed, not a list: the report flattens dicts into rows but prints a list as one cell
        out["achieved"][f"{r['workload']} n{r['n_elements']} b{r['batch']} t{r['threads']}"] = a
    for name, key in (("single_tail", dict(workload=W.SINGLE_TAIL)),
                      ("batch_16", dict(workload=W.BATCH, batch=16)),
                      ("rod_1000", dict(workload=W.RESOLUTION, n_elements=1000))):
        best = [(r, a) for r, a in achieved if all(r[k] == v for k, v in key.items())]
        if best:
            r, a = max(best, key=lambda ra: ra[0]["threads"])
            out[f"fraction_{name}"] = a["fraction_of_peak"]
            out[f"fraction_{name}_of_one_core_peak"] = a["fraction_of_one_core_peak"]
            out[f"fraction_{name}_threads"] = r["threads"]
    serial = [r for r in rows if r["code"] == OURS and r["batch"] > 1 and r["threads"] > 1 and r["cpu_s_per_wall_s"] < 1.3]
    if serial:
        out["parallelism_note"] = (
            f"{len(serial)} batched measurement(s) with threads > 1 ran on one busy thread (cpu/wall ~ 1): "
            "Taichi 1.7.4's CPU backend hands a parallel range-for to its threads in blocks of 512 "
            "iterations (loop_config(block_dim=...) is GPU-only), so the kernel's loop over <= 512 "
            "systems is one block on one thread")
    out["note"] = ("fraction_of_peak = our GFLOP/s (flops counted from the stages x element-steps/s) over the Taichi "
                   "FMA loop's GFLOP/s at the same thread count. The FMA loop is vectorised by LLVM "
                   "(4 doubles per instruction here); the solver kernel is essentially scalar, so its "
                   "attainable ceiling is about a quarter of this peak before divisions and latency.")
    return out


def projection_section(rows: list[dict], threads: list[int]) -> dict:
    steps = W.PAPER_STEPS
    out = {"duration_s": W.PAPER_DURATION_S, "dt_s": W.PAPER_DT_S, "steps": steps, "estimates": [],
           "note": "wall time = steps / measured steps_per_s at the paper's dt = 1e-7 s. The swimmer rows "
                   "are measured on the swimmer itself (workload 5, taichi_rods only; the full model's "
                   "stable step is below 1e-7 s, so its real cost is higher by 1e-7 / its dt); for "
                   "PyElastica the single tail and the 100-element rod (two 50-element tails) are lower "
                   "bounds. A batch of B advances B independent runs."}
    t_best = max(threads)
    bases = ((W.SINGLE_TAIL, 50, 1, "single tail (workload 1)"),
             (W.RESOLUTION, 100, 1, "one 100-element rod (two-tail proxy)"),
             (W.BATCH, 50, 16, "batch of 16 tails: 16 runs in one sweep"),
             (W.BATCH, 50, 256, "batch of 256 tails: 256 runs in one sweep"))
    bases += tuple((W.SWIMMER, r["n_elements"], 1, f"two-tail swimmer, {r.get('swimmer_model')} model (workload 5)")
                   for r in rows if r["workload"] == W.SWIMMER and r["threads"] == t_best)
    for workload, n, b, basis in bases:
        for code in (OURS, THEIRS):
            r = _find(rows, workload=workload, n_elements=n, batch=b, threads=t_best, code=code)
            if r is None:
                continue
            wall_h = steps / r["steps_per_s"] / 3600.0
            out["estimates"].append({"code": code, "basis": basis, "threads": t_best, "batch": b,
                                     "steps_per_s": r["steps_per_s"], "wall_hours": wall_h,
                                     "wall_hours_per_run": wall_h / b})
    return out


def agreement_section(tips: dict) -> dict:
    """Tip positions after identical step counts, relative to the tip deflection."""
    out = {"workload": W.SINGLE_TAIL, "tolerance": AGREEMENT_TOLERANCE, "by_threads": {}, "pass": None,
           "max_relative_difference": None}
    rest = W.tip_rest_position_m()
    worst = None
    for (workload, threads), pair in sorted(tips.items()):
        if OURS not in pair or THEIRS not in pair:
            continue
        (x_ours, n_ours), (x_ref, n_ref) = pair[OURS], pair[THEIRS]
        deflection = float(np.linalg.norm(x_ref - rest))
        rel = float(np.linalg.norm(x_ours - x_ref) / deflection) if deflection > 0 else math.inf
        entry = {"steps": n_ours, "pyelastica_steps": n_ref, "tip_deflection_m": deflection,
                 "relative_difference": rel, "ours_tip_m": x_ours.tolist(), "pyelastica_tip_m": x_ref.tolist()}
        if workload == W.SINGLE_TAIL:
            out["by_threads"][str(threads)] = entry
            if n_ours != n_ref:
                rel = math.inf
            worst = rel if worst is None else max(worst, rel)
        else:
            out.setdefault("informational", {}).setdefault(workload, {})[str(threads)] = entry
    if worst is not None:
        out["max_relative_difference"] = worst
        out["pass"] = bool(worst <= AGREEMENT_TOLERANCE)
    some = next(iter(out["by_threads"].values()), None)
    if some:
        out["dt_s"] = W.workload_dt_s(50)
        out["tip_force_n"] = W.TIP_FORCE_N
        out["ramp_s"] = W.RAMP_S
    if "informational" in out:
        out["informational_note"] = (
            "workload 2 (slender body theory) is not held to the bar: PyElastica 1.0.0 averages node "
            "velocities to elements weighted by node mass (so its end elements differ) and uses the "
            "current length and radius in ln(L/r); taichi_rods uses the plain average and rest values")
    return out


# -- output -----------------------------------------------------------------------------------
def write_json_atomic(data: dict, out_file: Path) -> None:
    text = strict_json.dumps(data, indent=1)
    write_atomic(out_file, lambda fh: fh.write(text.encode("utf-8")))


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def print_report(console, data: dict) -> None:
    from rich.table import Table

    rows = data["results"]
    table = Table(title="Element-steps/s, median of timed repeats (taichi_rods vs PyElastica)")
    for col in ("workload", "n el", "batch", "threads", "taichi_rods", "PyElastica", "ratio",
                "ours cpu/wall", "ours busy thr", "ours spread", "compile s (ours/PyE)"):
        table.add_column(col, justify="left" if col == "workload" else "right")
    for ours in (r for r in rows if r["code"] == OURS):
        theirs = next((r for r in rows if r["code"] == THEIRS and all(r[k] == ours[k] for k in MATCH)), None)
        ratio = ours["element_steps_per_s"] / theirs["element_steps_per_s"] if theirs else None
        table.add_row(ours["workload"], str(ours["n_elements"]), str(ours["batch"]), str(ours["threads"]),
                      f"{ours['element_steps_per_s']:.3e}",
                      f"{theirs['element_steps_per_s']:.3e}" if theirs else "—",
                      f"{ratio:.2f}x" if ratio else "—", f"{ours['cpu_s_per_wall_s']:.2f}",
                      str(ours["busy_threads"]), f"{ours['spread']:.2f}",
                      f"{ours['compile_s']:.2f} / {theirs['compile_s']:.2f}" if theirs else f"{ours['compile_s']:.2f}")
    console.print(table)

    bar_table = Table(title="The issue's bars")
    for col in ("bar", "measured", "pass"):
        bar_table.add_column(col)
    for b in data["bars"]:
        m = b.get("measured_ratio", b.get("measured"))
        shown = f"{m:.2f}x" if b.get("required_ratio") and m is not None else _fmt(m)
        if b.get("required_fraction") is not None and m is not None:
            shown = f"{m:.1%}"
        bar_table.add_row(b["bar"], shown, {True: "[green]pass[/]", False: "[red]MISSED[/]", None: "—"}[b["pass"]])
    console.print(bar_table)

    lim = data["limit"]
    peaks = ", ".join(f"{t} thr {p['gflop_per_s']:.1f}" for t, p in lim["fp64_peak"].items())
    console.print(f"Limit: {lim['flops']['per_element_step']:.1f} flop per element-step (50-element tail, "
                  f"counted from the stages); Taichi FMA loop FP64 GFLOP/s: {peaks}")
    for key in ("single_tail", "batch_16", "rod_1000"):
        if f"fraction_{key}" in lim:
            console.print(f"  {key}: {100 * lim[f'fraction_{key}']:.1f} % of the {lim[f'fraction_{key}_threads']}"
                          f"-thread FMA peak ({100 * lim[f'fraction_{key}_of_one_core_peak']:.1f} % of one core's)")
    console.print(f"Projection of the paper's {data['projection']['duration_s']:g} s run "
                  f"({data['projection']['steps']:.3g} steps at dt = {data['projection']['dt_s']:g} s):")
    for e in data["projection"]["estimates"]:
        console.print(f"  {e['code']:<12} {e['basis']:<45} {e['wall_hours']:9.2f} h"
                      + (f"  ({e['wall_hours_per_run']:.2f} h per run)" if e["batch"] > 1 else ""))
    ag = data["agreement"]
    console.print(f"Agreement (workload 1 tip, relative to its deflection): "
                  f"{_fmt(ag.get('max_relative_difference'))} (tolerance {ag['tolerance']:g}) "
                  + {True: "[green]pass[/]", False: "[red]FAIL[/]", None: "not measured"}[ag.get("pass")])
    for s in data["skipped"]:
        console.print(f"Skipped: {s['workload']} ({s['code']}): {s['reason']}")
    m = data["machine"]
    console.print(f"Load average before / after: {m['load_average_before']} / {m['load_average_after']}")


# -- entry point ------------------------------------------------------------------------------
def run_bench(threads: list[int], arch: str, quick: bool, out_file: Path, batches: list[int] | None = None,
              rod_elements: list[int] | None = None, ours_only: bool = False, flagellum: bool = False) -> int:
    """Run the workloads, write one JSON file, print a table. Returns the exit code.

    Given batches and/or rod_elements, only workload 3 at those batch sizes and workload 4 at
    those element counts are measured (workloads.selected); flagellum: workload 7 too (alone
    without them); ours_only leaves PyElastica out."""
    from rich.console import Console

    console = Console()
    if not console.is_terminal:          # a log or a pipe: wide enough for the table
        console = Console(width=170)
    try:
        threads = sorted(dict.fromkeys(int(t) for t in (threads or [1, 2])))
    except (TypeError, ValueError):
        console.print(f"[red]bench: --threads: expected integers, got {threads!r}[/]")
        return 2
    try:
        for t in threads:
            check_threads(t)
    except InputError as exc:
        console.print(f"bench: {exc}", style="red", markup=False)
        return 2
    if arch not in ("cpu", "cuda"):
        console.print(f"[red]bench: --arch: got {arch!r}; allowed: cpu, cuda[/]")
        return 2

    from taichi_rods.runtime import provenance
    from taichi_rods import runtime

    try:
        wl = W.selected(list(batches or ()), list(rod_elements or ())) if batches or rod_elements else None
        if flagellum:
            wl = (wl or []) + [W.flagellum_workload()]
    except InputError as exc:
        console.print(f"[red]bench: {exc}[/]")
        return 2
    try:
        runtime.init(arch, threads[0])
    except RuntimeError as exc:
        console.print(f"[red]bench: --arch {arch}: {exc}. Nothing was measured; run with --arch cpu "
                      "or on a machine with a CUDA GPU.[/]")
        return 3
    try:
        data = _run(console, threads, arch, quick, Path(out_file), provenance, runtime, wl, ours_only)
    except KeyboardInterrupt:
        console.print(f"[red]bench: {interrupts.stopped_by()}; no file written[/]")
        return interrupts.exit_code()
    except Exception as exc:  # noqa: BLE001 - report, never a bare traceback
        last = traceback.extract_tb(exc.__traceback__)[-1]
        console.print(f"[red]bench failed: {type(exc).__name__}: {exc} "
                      f"(at {Path(last.filename).name}:{last.lineno}); no file written[/]")
        return 1
    print_report(console, data)
    console.print(f"wrote {out_file}")
    return 0


def _run(console, threads, arch, quick, out_file, provenance, runtime, wl=None, ours_only=False) -> dict:
    plan = QUICK if quick else FULL
    load_before = [round(x, 2) for x in os.getloadavg()]
    t_start = time.perf_counter()
    skipped = W.skipped(quick)
    if wl is None:
        wl = W.workloads(quick)
    else:
        skipped.append({"workload": "others", "code": "both", "reason": "not selected: only "
                        + ", ".join(w.label for w in wl)})
    pye_missing = "left out (--ours-only)" if ours_only else W.pyelastica_available()
    if pye_missing:
        skipped.append({"workload": "all", "code": THEIRS, "reason": pye_missing})
    rows, tips, peaks = [], {}, {}
    numba_threads = {}
    for t in threads:
        runtime.init(arch, t)
        numba_threads[t] = set_numba_threads(t)
        for w in wl:
            console.print(f"[dim]t={t} {w.label}[/]")
            row, case = measure(OursCase, w, arch, t, plan)
            rows.append(row)
            if w.fixed_steps:
                tips.setdefault((w.workload, t), {})[OURS] = (case.tip_m(), case.steps)
            del case
            if pye_missing or w.swimmer_model:
                continue
            if w.batch > 1 and t > 1:  # a batch on t cores: t processes of one thread (pyelastica_processes.py)
                rows.append(pyelastica_processes.measure(w, t, plan))
                continue
            row, case = measure(PyElasticaCase, w, arch, t, plan)
            row["numba_threads"] = numba_threads[t]
            row["processes"] = 1
            row["note"] = "PyElastica 1.0.0 kernels are serial numba (no prange): numba threads do not speed it up"
            rows.append(row)
            if w.fixed_steps:
                tips.setdefault((w.workload, t), {})[THEIRS] = (case.tip_m(), case.steps)
            del case
        if arch == "cpu":
            peaks[t] = flops.measure_fp64_peak(t, arch, plan.fma_seconds, plan.fma_repeats)
    runtime.init(arch, threads[-1])
    ratio_rows = ratios(rows)
    agreement = agreement_section(tips)
    prov = provenance.collect(threads=None)
    data = {
        "machine": {"cpu": prov["cpu"], "cpu_count": prov["cpu_count"], "platform": prov["platform"],
                    "python": prov["python"], "date_utc": prov["date_utc"],
                    "load_average_before": load_before,
                    "load_average_after": [round(x, 2) for x in os.getloadavg()],
                    "bench_wall_s": None},
        "versions": {**prov["packages"], "git_commit": prov["git_commit"], "git_dirty": prov["git_dirty"]},
        "backend": prov.get("backend"),
        "settings": {"quick": quick, "arch": arch, "threads": threads, "repeats": plan.repeats,
                     "warmup_launches": plan.warmup_launches, "target_s_per_repeat": plan.target_s,
                     "fixed_steps": plan.fixed_steps, "statistic": "median of the timed repeats",
                     "numba_threads": {str(k): v for k, v in numba_threads.items()},
                     "tail": {"width_m": W.WIDTH_M, "thickness_m": W.THICKNESS_M, "E_pa": W.E_PDMS_PA,
                              "density_kg_m3": W.DENSITY_KG_M3, "length_m": W.LENGTH_M,
                              "rod_radius_m": W.RADIUS_M, "rod_E_pa": W.E_ROD_PA,
                              "viscosity_pa_s": W.VISCOSITY_PA_S, "tip_force_n": W.TIP_FORCE_N,
                              "ramp_s": W.RAMP_S},
                     "pyelastica_units": "mm, g, s (1 Pa = 1 g/(mm s^2); 1 N = 1e6 g mm/s^2)"},
        "results": rows,
        "ratios": ratio_rows,
        "limit": limit_section(rows, peaks, arch),
        "projection": projection_section(rows, threads),
        "agreement": agreement,
        "skipped": skipped,
    }
    data["bars"] = bars(ratio_rows, agreement, threads, data["limit"], rows)
    data["machine"]["bench_wall_s"] = time.perf_counter() - t_start
    write_json_atomic(data, out_file)
    return data
