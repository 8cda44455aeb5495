"""Building the comparison report: results folder (+ bench file) -> comparison.html and comparison.pdf."""
from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

from taichi_rods.io.atomic import Staged

from .bench import throughput_section
from .cases import cases_section
from .html import render_html
from .inputs import inputs_section
from .load import load_results
from .model import Document
from .pdf import render_pdf
from .provenance import provenance_section
from .scoreboard import scoreboard_section

OUTPUT_NAMES = ("comparison.html", "comparison.pdf")
TITLE = "taichi-rods vs. the PNAS 2019 biohybrid swimmer model: comparison report"


def make_document(results_dir: Path, bench_file: Path | None) -> Document:
    """The report's content, independent of the output format."""
    skip = (Path(bench_file),) if bench_file is not None else ()
    entries = load_results(Path(results_dir), skip)
    now = datetime.now(timezone.utc).isoformat(timespec="seconds")
    subtitle = [f"Generated {now} (UTC) from the results folder {Path(results_dir).resolve()}"
                + (f" and the bench file {Path(bench_file).name}" if bench_file is not None else "") + ".",
                "Paper values and their locations come from taichi_rods/paper/paper_values.toml (supplementary "
                "information of Aydin et al., Neuromuscular actuation of biohybrid motile bots, PNAS 2019)."]
    if not Path(results_dir).is_dir():
        subtitle.append(f"The results folder {results_dir} does not exist.")
    blocks = [*scoreboard_section(entries), *cases_section(entries, Path(results_dir)),
              *inputs_section(entries), *throughput_section(bench_file), *provenance_section(entries)]
    return Document(TITLE, subtitle, blocks)


def build_report(results_dir: Path, bench_file: Path | None, out_dir: Path) -> tuple[Path, Path]:
    """Write comparison.html and comparison.pdf into out_dir (staged: a failed write replaces
    neither) and return their paths."""
    doc = make_document(Path(results_dir), Path(bench_file) if bench_file is not None else None)
    out_dir = Path(out_dir)
    html_path, pdf_path = out_dir / "comparison.html", out_dir / "comparison.pdf"
    html, pdf = render_html(doc), render_pdf(doc)
    with Staged() as staged:  # both written, or neither replaced
        staged.write(html_path, lambda fh: fh.write(html.encode("utf-8")))
        staged.write(pdf_path, lambda fh: fh.write(pdf))
        staged.commit()
    return html_path, pdf_path
