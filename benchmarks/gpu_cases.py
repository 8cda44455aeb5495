"""The runs the GPU check compares between architectures: the fast frequency-response and
table-s3 validation cases and a small sperm-collapse subset, run on one architecture into one
result folder, with a manifest saying which sources and settings made them.

The subset is a few reduced two-tail swimmers of the sperm-collapse sweep (10 um tails, three
Sperm numbers), driven by `motion` (swimmer.base_motion: the prescribed base displacement of the
paper's S10 analysis where the design has it, else the leg-tip motion), for SUBSET_PERIODS
contraction periods: long enough for a velocity, short enough for a GPU running each swimmer on
one thread. It writes `sperm-subset.json` in the validation result format with two tables: the
per-swimmer summary and the head and tail-tip trajectories.
"""
from __future__ import annotations

import hashlib
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from taichi_rods.io import strict_json
from taichi_rods.runtime import provenance
from taichi_rods.io.atomic import write_atomic
from taichi_rods.errors import InputError

CASES = ("frequency-response", "table-s3")
PROFILE = "fast"
SUBSET = "sperm-subset"
SUBSET_THICKNESS_M = 10e-6
SUBSET_SPERM_NUMBERS = (1.4, 2.1, 3.8)
SUBSET_PERIODS = 4.0
MANIFEST = "manifest.json"
ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("taichi_rods", "validation", "benchmarks", "reports")  # the project's code in the tree
DATA_FILES = ("taichi_rods/paper/paper_values.toml",)  # read by the cases, not imported


def base_motions() -> tuple[str, ...]:
    """The choices of swimmer.base_motion in this tree's design file."""
    from taichi_rods.swimmer.design import FIELDS

    return tuple(next(f for f in FIELDS if f.name == "swimmer_base_motion").allowed)


def default_motion() -> str:
    """The prescribed base displacement where the design has it, else the leg-tip motion."""
    return "displacement" if "displacement" in base_motions() else "leg-tip"


def loaded_sources(root: Path = ROOT) -> list[str]:
    """The tree's files this process has used so far: every module imported from the tree (so the
    runs' own code, however it changes) and the data files. A reference is stale when one of
    them differs; edits to code the runs never import (the command line, the reports) are not."""
    files = set(DATA_FILES)
    for module in list(sys.modules.values()):
        path = getattr(module, "__file__", None)
        if path and Path(path).resolve().is_relative_to(root):
            rel = Path(path).resolve().relative_to(root)
            if rel.parts[0] in PACKAGES:
                files.add(rel.as_posix())
    return sorted(files)


def file_hashes(files, root: Path = ROOT) -> dict[str, str]:
    """sha256 of each file's bytes ("missing" for a file that is not there), by relative path."""
    out = {}
    for rel in sorted(files):
        p = Path(root) / rel
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "missing"
    return out


def changed_sources(sources: dict[str, str], root: Path = ROOT) -> list[str]:
    """The files of a manifest's `sources` whose bytes differ now."""
    now = file_hashes(sources, root)
    return [f for f, h in sources.items() if now[f] != h]


def subset_designs(motion: str, periods: float = SUBSET_PERIODS):
    """The subset's designs: the fast reference swimmer with 10 um tails at SUBSET_SPERM_NUMBERS."""
    from taichi_rods_validation.swimmer_common import length_for_sperm_number, reference_design

    if motion not in base_motions():
        raise InputError(f"motion: got {motion!r}; allowed: {', '.join(base_motions())}")
    if not periods > 0:
        raise InputError(f"periods: got {periods!r}; allowed: > 0")
    base = reference_design(PROFILE, swimmer_base_motion=motion, tail_thickness_m=SUBSET_THICKNESS_M)
    base = base.replace(run_duration_s=periods / base.muscle_frequency_hz,
                        run_steady_start_periods=min(base.run_steady_start_periods, periods / 2))
    return [base.replace(tail_length_m=length_for_sperm_number(base, sp)) for sp in SUBSET_SPERM_NUMBERS]


def subset_tables(runs) -> dict[str, pd.DataFrame]:
    """The per-swimmer summary and the recorded head and tail-tip positions. Left out: what the
    swimmer's mirror symmetry makes zero (the head's y, its lateral amplitude), which holds only
    round-off (1e-13 m), and no relative bar can judge round-off against itself."""
    summary, track = [], []
    for i, r in enumerate(runs):
        s = r.summary
        summary.append({"swimmer": i, "tail_length_m": r.design.tail_length_m, "sperm_number": s["sperm_number"],
                        "velocity_m_per_s": s["velocity_m_per_s"],
                        "forward_velocity_m_per_s": s.get("forward_velocity_m_per_s")})
        for k, t in enumerate(r.times_s):
            row = {"swimmer": i, "time_s": t, "head_x_m": r.head_m[k, 0]}
            for j in range(r.tail_tips_m.shape[1]):
                row[f"tip{j}_x_m"] = r.tail_tips_m[k, j, 0]
                row[f"tip{j}_y_m"] = r.tail_tips_m[k, j, 1]
            track.append(row)
    return {SUBSET: pd.DataFrame(summary), f"{SUBSET}-trajectory": pd.DataFrame(track)}


def run_subset(out_dir: Path, arch: str, motion: str, periods: float = SUBSET_PERIODS) -> Path:
    """Run the sperm-collapse subset as one batch on `arch`; returns the JSON written."""
    from taichi_rods.swimmer.run import SwimmerBatch
    from taichi_rods_validation.result import write_table

    wall0 = time.perf_counter()
    designs = subset_designs(motion, periods)
    batch = SwimmerBatch(designs, arch=arch)
    if not batch.run():
        raise KeyboardInterrupt
    out_dir = Path(out_dir)
    tables = {name: write_table(out_dir, name, frame) for name, frame in subset_tables(batch.results()).items()}
    result = {"case": SUBSET, "profile": PROFILE, "arch": arch, "motion": motion, "periods": periods,
              "sperm_numbers": list(SUBSET_SPERM_NUMBERS), "tail_thickness_m": SUBSET_THICKNESS_M,
              "dt_s": batch.dt_s, "steps": int(batch.sim.state.step), "wall_time_s": time.perf_counter() - wall0,
              "checks": [], "tables": tables, "provenance": provenance.collect()}
    return write_json(out_dir / f"{SUBSET}.json", result)


def manifest(arch: str, cases: list[str], motion: str | None, periods: float | None, device: str | None = None) -> dict:
    """What made a result folder: sources (digest, commit), architecture, cases, subset settings."""
    prov = provenance.collect()
    return {"arch": arch, "device": device, "cases": list(cases), "profile": PROFILE, "subset_motion": motion,
            "subset_periods": periods if motion else None, "git_commit": prov["git_commit"],
            "git_dirty": prov["git_dirty"], "packages": prov["packages"], "cpu": prov["cpu"],
            "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}


def with_sources(data: dict, files, root: Path = ROOT) -> dict:
    """data with the files used and the hash of each."""
    return dict(data, sources=file_hashes(files, root))


def merged_manifest(old: dict | None, new: dict, root: Path = ROOT) -> dict:
    """A folder filled by several runs (one case each, same architecture): the cases and the
    sources of all, the subset settings of the run that made the subset."""
    if not old or old.get("arch") != new["arch"]:
        return new
    out = dict(new, cases=sorted(set(old.get("cases", [])) | set(new["cases"])))
    if new["subset_motion"] is None:
        out["subset_motion"], out["subset_periods"] = old.get("subset_motion"), old.get("subset_periods")
    return with_sources(out, sorted(set(old.get("sources", [])) | set(new.get("sources", []))), root)


def write_json(path: Path, data: dict) -> Path:
    return write_atomic(path, lambda fh: fh.write(strict_json.dumps(data, indent=1).encode("utf-8")))


def write_manifest(out_dir: Path, data: dict) -> Path:
    return write_json(Path(out_dir) / MANIFEST, data)


def read_manifest(folder: Path) -> dict | None:
    import json

    path = Path(folder) / MANIFEST
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def run_all(out_dir: Path, arch: str, cases: list[str], motion: str | None, periods: float,
            threads: int | None = None, device: str | None = None) -> int:
    """The named validation cases, then the subset (motion None: none), into out_dir; the
    manifest first, so a folder cut short by a timeout still says what it was. Returns the
    validation runner's exit code (1 where a check of a case failed: informational here)."""
    from taichi_rods_validation.runner import run_cases

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    old = read_manifest(out_dir)
    this = manifest(arch, cases, motion, periods, device)
    write_manifest(out_dir, merged_manifest(old, with_sources(this, loaded_sources())))
    code = run_cases(list(cases), PROFILE, out_dir, threads, arch=arch) if cases else 0
    if motion:
        run_subset(out_dir, arch, motion, periods)
    write_manifest(out_dir, merged_manifest(old, with_sources(this, loaded_sources())))  # all it imported
    return code
