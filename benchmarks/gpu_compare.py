"""Command line of the GPU check (benchmarks/gpu_check.sh): run the compared cases on one
architecture, and compare two result folders.

    python -m taichi_rods_benchmarks.gpu_compare require-cuda
    python -m taichi_rods_benchmarks.gpu_compare cases --arch cuda --out OUT/cuda [--case NAME ...] [--subset MOTION|none]
    python -m taichi_rods_benchmarks.gpu_compare compare --reference benchmarks/cpu-reference --results OUT/cuda --out OUT/comparison.json
    python -m taichi_rods_benchmarks.gpu_compare reference-status

The CPU reference the check compares with is made by the same `cases` command on the CPU
(about 3.5 minutes on 2 cores), again whenever reference-status says it is stale:

    python -m taichi_rods_benchmarks.gpu_compare cases --arch cpu --out benchmarks/cpu-reference

Exit codes: 0 done (compare: every table within the tolerance; reference-status: current), 1 tables
differ (reference-status: stale), 2 bad arguments or unreadable folders, 3 no CUDA device.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

NO_CUDA = 3
REFERENCE = Path(__file__).resolve().parent / "cpu-reference"


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def parser() -> argparse.ArgumentParser:
    from taichi_rods_validation.runner import CASES as ALL_CASES

    from .gpu_cases import CASES, SUBSET_PERIODS, base_motions, default_motion
    from .table_compare import DEFAULT_TOLERANCE

    p = argparse.ArgumentParser(prog="python -m taichi_rods_benchmarks.gpu_compare", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("require-cuda", help="exit 3 with one line when no CUDA device can be used")
    c = sub.add_parser("cases", help="run the compared cases on one architecture into a folder")
    c.add_argument("--arch", choices=("cpu", "cuda"), required=True)
    c.add_argument("--out", type=Path, required=True, help="result folder (created)")
    c.add_argument("--case", dest="cases", action="append", choices=sorted(ALL_CASES),
                   help=f"validation case (repeatable; default {' and '.join(CASES)})")
    c.add_argument("--no-cases", action="store_true", help="run no validation case (only the subset)")
    c.add_argument("--subset", choices=(*base_motions(), "none"), default=default_motion(),
                   help="base motion of the sperm-collapse subset, or none (default: %(default)s)")
    c.add_argument("--periods", type=_positive, default=SUBSET_PERIODS,
                   help="contraction periods the subset runs (default: %(default)s)")
    c.add_argument("--threads", type=int, default=None, help="CPU threads (cpu only; default all cores)")
    c.add_argument("--device", default=None, help="device name to record in the manifest")
    r = sub.add_parser("reference-status", help="whether the CPU reference was made from the sources in this tree")
    r.add_argument("--reference", type=Path, default=REFERENCE)
    k = sub.add_parser("compare", help="compare a result folder with the reference, table by table")
    k.add_argument("--reference", type=Path, required=True)
    k.add_argument("--results", type=Path, required=True)
    k.add_argument("--out", type=Path, default=None, help="JSON report (default: RESULTS/comparison.json)")
    k.add_argument("--tolerance", type=_positive, default=DEFAULT_TOLERANCE,
                   help="largest relative difference per column (default: %(default)g)")
    return p


def _init(arch: str, threads: int | None) -> str | None:
    """Start Taichi on arch; None, or the one-line reason it could not."""
    from taichi_rods import runtime

    try:
        runtime.init(arch, threads)
    except (RuntimeError, ValueError) as exc:  # no device; InputError is a ValueError
        return f"--arch {arch}: {' '.join(str(exc).split())}"
    return None


def require_cuda() -> int:
    reason = _init("cuda", None)
    if reason:
        print(f"gpu-check: no CUDA device: {reason}", file=sys.stderr)
        return NO_CUDA
    print("gpu-check: CUDA device available")
    return 0


def cases(args) -> int:
    from .gpu_cases import CASES, run_all

    if args.threads is not None and (args.threads < 1 or args.arch != "cpu"):
        print("gpu-check: --threads: an integer >= 1, with --arch cpu only", file=sys.stderr)
        return 2
    reason = _init(args.arch, args.threads)
    if reason:
        print(f"gpu-check: {reason}", file=sys.stderr)
        return NO_CUDA if args.arch == "cuda" else 2
    names = [] if args.no_cases else (args.cases or list(CASES))
    motion = None if args.subset == "none" else args.subset
    code = run_all(args.out, args.arch, names, motion, args.periods, args.threads, args.device)
    print(f"gpu-check: {args.arch} results in {args.out}" + (" (a validation check failed: see above)" if code else ""))
    return 0


def staleness(reference: Path, results: Path) -> dict:
    """Whether the reference was made from the sources now in the tree, and with the subset's
    settings the results used."""
    from .gpu_cases import changed_sources, read_manifest

    ref, new = read_manifest(reference), read_manifest(results)
    sources = (ref or {}).get("sources") or {}
    out = {"reference_manifest": ref, "results_manifest": new, "notes": [],
           "changed_sources": changed_sources(sources) if sources else None}
    out["reference_current"] = bool(sources) and not out["changed_sources"]
    if not out["reference_current"]:
        why = (f"{', '.join(out['changed_sources'])} changed since it was made" if sources
               else "its manifest lists no sources")
        out["notes"].append(f"the reference is not from this tree's sources ({why}): regenerate it on the CPU "
                            f"with `python -m taichi_rods_benchmarks.gpu_compare cases --arch cpu --out {reference}`")
    for key in ("subset_motion", "subset_periods", "profile"):
        if ref and new and ref.get(key) != new.get(key):
            out["notes"].append(f"{key}: {new.get(key)!r} in the results, {ref.get(key)!r} in the reference")
    return out


def reference_status(reference: Path) -> int:
    s = staleness(reference, reference)
    if s["reference_current"]:
        print(f"gpu-check: {reference} is current (made from the sources in this tree)")
        return 0
    print(f"gpu-check: {reference} is stale: {s['notes'][0]}")
    return 1


def compare(args) -> int:
    from taichi_rods.errors import InputError

    from .runner import write_json_atomic
    from .table_compare import compare_folders, summary_lines

    try:
        report = compare_folders(args.reference, args.results, args.tolerance)
    except InputError as exc:
        print(f"gpu-check: compare: {exc}", file=sys.stderr)
        return 2
    report.update(staleness(args.reference, args.results))
    out = args.out or Path(args.results) / "comparison.json"
    write_json_atomic(report, out)
    for line in summary_lines(report) + [f"note: {n}" for n in report["notes"]]:
        print(line)
    print(f"wrote {out}")
    return 0 if report["pass"] else 1


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.command == "require-cuda":
        return require_cuda()
    if args.command == "cases":
        return cases(args)
    if args.command == "reference-status":
        return reference_status(args.reference)
    return compare(args)


if __name__ == "__main__":
    sys.exit(main())
