"""Compare the tables of two result folders (validation `<case>.json` plus CSV tables, as
validation/result.py writes them): the same runs on two architectures should agree column by
column.

A column's difference is relative to the column's own scale: max |a - b| / max |b| over its rows,
b the reference. A signal that crosses zero is then judged against its amplitude, not against
its value near the crossing. NaN must sit in the same rows of both; text columns must be equal.
Each case's checks (their measured values) are compared as one more table, `<case>:checks`.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from taichi_rods.errors import InputError

DEFAULT_TOLERANCE = 1e-9
CHECK_COLUMNS = ("value", "reference_value", "rel_error")


def column_difference(ref: pd.Series, new: pd.Series) -> dict:
    """Worst difference of one column: {"max_rel_diff", "max_abs_diff", "worst_row"}; inf where
    NaN rows or text values differ."""
    if pd.api.types.is_numeric_dtype(ref) and pd.api.types.is_numeric_dtype(new):
        a = new.to_numpy(dtype=float)
        b = ref.to_numpy(dtype=float)
        nan_a, nan_b = np.isnan(a), np.isnan(b)
        if not np.array_equal(nan_a, nan_b):
            row = int(np.nonzero(nan_a != nan_b)[0][0])
            return {"max_rel_diff": math.inf, "max_abs_diff": math.inf, "worst_row": row,
                    "note": "NaN in different rows"}
        ok = ~nan_b
        if not ok.any():
            return {"max_rel_diff": 0.0, "max_abs_diff": 0.0, "worst_row": None}
        diff = np.abs(a[ok] - b[ok])
        k = int(np.argmax(diff))
        worst = float(diff[k])
        scale = float(np.max(np.abs(b[ok])))
        rel = worst / scale if scale > 0 else (0.0 if worst == 0 else math.inf)
        return {"max_rel_diff": rel, "max_abs_diff": worst, "worst_row": int(np.nonzero(ok)[0][k])}
    same = ref.astype(str).to_numpy() == new.astype(str).to_numpy()
    if same.all():
        return {"max_rel_diff": 0.0, "max_abs_diff": 0.0, "worst_row": None}
    return {"max_rel_diff": math.inf, "max_abs_diff": math.inf, "worst_row": int(np.nonzero(~same)[0][0]),
            "note": "text values differ"}


def compare_frames(name: str, ref: pd.DataFrame, new: pd.DataFrame, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """One table: per column its worst difference, the worst column, and pass. Different columns
    or shapes are an InputError naming the table."""
    if list(ref.columns) != list(new.columns):
        only_ref = [c for c in ref.columns if c not in new.columns]
        only_new = [c for c in new.columns if c not in ref.columns]
        raise InputError(f"table {name}: columns differ (only in the reference: {only_ref}, only in the results: "
                         f"{only_new}{'' if only_ref or only_new else ', same names in another order'})")
    if ref.shape != new.shape:
        raise InputError(f"table {name}: shape {new.shape} in the results, {ref.shape} in the reference")
    columns = {c: column_difference(ref[c], new[c]) for c in ref.columns}
    for entry in columns.values():
        entry["pass"] = bool(entry["max_rel_diff"] <= tolerance)
    worst = max(columns, key=lambda c: columns[c]["max_rel_diff"]) if columns else None
    return {"table": name, "rows": int(ref.shape[0]), "columns": columns, "worst_column": worst,
            "worst_rel_diff": columns[worst]["max_rel_diff"] if worst else 0.0,
            "pass": all(e["pass"] for e in columns.values()), "error": None}


def checks_frame(result: dict) -> pd.DataFrame:
    """A case's checks as a table: name and the measured numbers."""
    rows = [{"name": c["name"], **{k: c.get(k) for k in CHECK_COLUMNS}} for c in result.get("checks", [])]
    return pd.DataFrame(rows, columns=["name", *CHECK_COLUMNS]).astype({k: float for k in CHECK_COLUMNS})


def folder_tables(folder: Path) -> dict[str, pd.DataFrame]:
    """Every table of a result folder: the CSVs each `<case>.json` names, and its checks."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder")
    out = {}
    for path in sorted(folder.glob("*.json")):
        try:
            result = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not readable as JSON ({exc})") from exc
        if not isinstance(result, dict) or "case" not in result:
            continue  # a manifest or a comparison, not a case result
        out[f"{result['case']}:checks"] = checks_frame(result)
        for name, file in result.get("tables", {}).items():
            out[name] = pd.read_csv(folder / file)
    return out


def compare_folders(reference: Path, results: Path, tolerance: float = DEFAULT_TOLERANCE) -> dict:
    """Every reference table against the same table in results. A table missing from results or
    not comparable is reported with its error and fails; extra result tables are listed."""
    ref_tables = folder_tables(reference)
    if not ref_tables:
        raise InputError(f"{reference}: no case results (<case>.json) to compare against")
    new_tables = folder_tables(results)
    tables = []
    for name, ref in ref_tables.items():
        if name not in new_tables:
            tables.append({"table": name, "pass": False, "error": f"table {name}: missing in {results}"})
            continue
        try:
            tables.append(compare_frames(name, ref, new_tables[name], tolerance))
        except InputError as exc:
            tables.append({"table": name, "pass": False, "error": str(exc)})
    return {"tolerance": tolerance, "reference": str(reference), "results": str(results),
            "tables": tables, "extra_tables": sorted(set(new_tables) - set(ref_tables)),
            "pass": all(t["pass"] for t in tables)}


def summary_lines(report: dict) -> list[str]:
    """One line per table, and per failing column, for a log."""
    lines = []
    for t in report["tables"]:
        if t.get("error"):
            lines.append(f"FAIL {t['table']}: {t['error']}")
            continue
        lines.append(f"{'ok  ' if t['pass'] else 'FAIL'} {t['table']}: worst {t['worst_rel_diff']:.3g} "
                     f"({t['worst_column']}, {t['rows']} rows)")
        for col, c in t["columns"].items():
            if not c["pass"]:
                lines.append(f"       column {col}: {c['max_rel_diff']:.3g} relative at row {c['worst_row']}"
                             + (f" ({c['note']})" if c.get("note") else ""))
    verdict = "agree" if report["pass"] else "DIFFER"
    lines.append(f"{verdict}: every table within {report['tolerance']:g} relative" if report["pass"] else
                 f"{verdict}: some tables exceed {report['tolerance']:g} relative or could not be compared")
    return lines
