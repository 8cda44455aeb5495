"""Section 4: throughput from a bench file, ours beside PyElastica's, as tables and plots."""
from __future__ import annotations

from pathlib import Path

from matplotlib.ticker import NullFormatter

from .fmt import full, num
from .load import read_json
from .model import Cell, Figure, Heading, Para, Table, kv_table
from .plotting import new_figure, png, styled

COLUMNS = ("workload", "code", "n_elements", "batch", "arch", "threads", "steps_per_s", "element_steps_per_s",
           "compile_s", "peak_rss_mb")
OURS, THEIRS = "taichi_rods", "pyelastica"
MATCH = ("workload", "n_elements", "batch", "threads")


def load_bench(path: Path) -> tuple[dict | None, str]:
    """The bench JSON, or None and why it could not be read."""
    try:
        data = read_json(Path(path))
    except (OSError, ValueError) as exc:
        return None, f"bench file {path}: unreadable ({exc})"
    if not isinstance(data, dict) or not isinstance(data.get("results", []), list):
        return None, f"bench file {path}: no 'results' list"
    return data, ""


def bench_rows(data: dict) -> list[dict]:
    """The result rows, element_steps_per_s filled in from steps_per_s where it is missing."""
    rows = []
    for r in data.get("results") or []:
        if not isinstance(r, dict):
            continue
        r = dict(r)
        if r.get("element_steps_per_s") is None:
            try:
                r["element_steps_per_s"] = float(r["steps_per_s"]) * r["n_elements"] * r.get("batch", 1)
            except (KeyError, TypeError, ValueError):
                pass
        rows.append(r)
    return sorted(rows, key=lambda r: tuple(_sort_key(r.get(k)) for k in (*MATCH, "code", "arch")))


def _sort_key(value) -> tuple:
    return (0, float(value), "") if isinstance(value, (int, float)) else (1, 0.0, str(value))


def _cell(value) -> Cell:
    return Cell(num(value), title=full(value))


def rows_table(rows: list[dict]) -> Table:
    """The documented columns of every row (other per-row keys stay in the bench JSON: a page
    cannot hold them all and still be read)."""
    return Table([h.replace("_", " ") for h in COLUMNS], [[_cell(r.get(k)) for k in COLUMNS] for r in rows],
                 "All benchmark rows (further per-row fields are in the bench JSON)", "bench")


def ratio_table(rows: list[dict]) -> Table | None:
    """taichi_rods over pyelastica element-steps/s for each matching (workload, n_elements, batch, threads)."""
    out = []
    for ours in (r for r in rows if r.get("code") == OURS):
        for theirs in (r for r in rows if r.get("code") == THEIRS and all(r.get(k) == ours.get(k) for k in MATCH)):
            a, b = ours.get("element_steps_per_s"), theirs.get("element_steps_per_s")
            ratio = a / b if isinstance(a, (int, float)) and isinstance(b, (int, float)) and b else None
            out.append([*(_cell(ours.get(k)) for k in MATCH), Cell(num(ours.get("arch"))),
                        Cell(num(theirs.get("arch"))), _cell(a), _cell(b),
                        Cell(f"{num(ratio, 3)}x" if ratio else "—", "pass" if ratio and ratio >= 1 else "")])
    if not out:
        return None
    return Table(["workload", "n elements", "batch", "threads", "our arch", "PyElastica arch",
                  "ours (element-steps/s)", "PyElastica (element-steps/s)", "ratio ours/PyElastica"], out,
                 "Speed-up: taichi_rods over PyElastica", "bench")


def _plot(rows: list[dict], x: str, label: str) -> Figure | None:
    fixed = [k for k in ("code", "workload", "n_elements", "batch", "arch", "threads") if k != x]
    series: dict[tuple, list[tuple]] = {}
    for r in rows:
        if isinstance(r.get(x), (int, float)) and isinstance(r.get("element_steps_per_s"), (int, float)):
            series.setdefault(tuple(r.get(k) for k in fixed), []).append((r[x], r["element_steps_per_s"]))
    series = {k: sorted(v) for k, v in series.items() if len(v) > 1}
    if not series:
        return None
    varying = [i for i, _ in enumerate(fixed) if len({k[i] for k in series}) > 1 or fixed[i] == "code"]
    fig, (ax,) = new_figure(height=3.6)
    for j, (key, points) in enumerate(sorted(series.items(), key=lambda kv: str(kv[0]))):
        style = "o-" if key[0] == OURS else "s--"
        ax.plot(*zip(*points), style, color=f"C{j % 10}", lw=1.1,
                label=" ".join(f"{fixed[i]}={key[i]}" if fixed[i] != "code" else str(key[i]) for i in varying))
    ax.set(xscale="log", yscale="log", xlabel=label, ylabel="element-steps per second")
    ticks = sorted({p[0] for points in series.values() for p in points})
    if len(ticks) <= 12:
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.legend(ncol=2 if len(series) > 6 else 1)
    return Figure(png(fig), f"Element-steps/s vs {label}: taichi_rods solid, PyElastica dashed.")


def throughput_section(bench_file: Path | None) -> list:
    blocks: list = [Heading("Throughput", 1, "throughput", new_page=True)]
    if bench_file is None:
        return blocks + [Para("No bench file given, so no throughput figures.", "muted")]
    data, error = load_bench(bench_file)
    if data is None:
        return blocks + [Para(f"Error: {error}", "error")]
    blocks.append(Para(f"From {Path(bench_file).name}."))
    for key in ("machine", "versions"):
        if key in data:
            blocks.append(kv_table(data[key], key.capitalize()))
    rows = bench_rows(data)
    if not rows:
        blocks.append(Para("The bench file has no result rows.", "muted"))
    else:
        blocks.append(rows_table(rows))
        ratios = ratio_table(rows)
        blocks.append(ratios or Para("No (workload, n_elements, batch, threads) has both a taichi_rods and a "
                                     "pyelastica row, so no speed-up ratio.", "muted"))
        with styled():
            figures = [_plot(rows, "batch", "batch size"), _plot(rows, "n_elements", "elements per rod")]
        blocks += [f for f in figures if f is not None]
    for key, value in data.items():
        if key not in ("machine", "versions", "results"):
            blocks.append(kv_table(value, f"'{key}'"))
    return blocks
