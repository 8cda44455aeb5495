"""Rendering the report's blocks to a paginated PDF with real, selectable text (fpdf2)."""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib
from fpdf import FPDF
from fpdf.fonts import FontFace
from PIL import Image

from .model import Document, Figure, Heading, Para, Table

_TTF = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
_FONTS = {"": "DejaVuSans.ttf", "B": "DejaVuSans-Bold.ttf", "I": "DejaVuSans-Oblique.ttf"}
FILL = {"pass": (223, 243, 224), "fail": (251, 213, 210), "error": (251, 213, 210),
        "missing": (255, 227, 179), "warn": (255, 244, 214)}
_STRONG = ("pass", "fail", "error", "missing")
TEXT = {"error": (122, 28, 18), "note": (110, 70, 0), "muted": (100, 100, 100)}


class _Writer(FPDF):
    def __init__(self, title: str) -> None:
        super().__init__(orientation="L", unit="mm", format="A4")
        self.report_title = title
        self.family = "helvetica"
        if all((_TTF / f).is_file() for f in _FONTS.values()):
            for style, name in _FONTS.items():
                self.add_font("DejaVu", style, str(_TTF / name))
            self.family = "DejaVu"
        self.set_auto_page_break(True, margin=14)
        self.set_margins(14, 12, 14)

    def text_of(self, text: str) -> str:
        """Text the current font can draw (the core font is Latin-1 only)."""
        return text if self.family == "DejaVu" else text.encode("latin-1", "replace").decode("latin-1")

    def footer(self) -> None:
        self.set_y(-10)
        self.set_font(self.family, "", 7)
        self.set_text_color(120, 120, 120)
        self.cell(0, 5, self.text_of(f"{self.report_title} · page {self.page_no()}/{{nb}}"), align="C")


def _heading(pdf: _Writer, h: Heading, after_heading: bool) -> None:
    if h.new_page and not after_heading and pdf.get_y() > pdf.t_margin + 5:
        pdf.add_page()
    size = {1: 15, 2: 12.5}.get(h.level, 10.5)
    if pdf.get_y() > pdf.page_break_trigger - 30:
        pdf.add_page()
    pdf.start_section(pdf.text_of(h.label), level=h.level - 1)
    pdf.set_font(pdf.family, "B", size)
    pdf.set_text_color(0, 0, 0)
    pdf.ln(2)
    pdf.multi_cell(0, size * 0.5, pdf.text_of(h.label), new_x="LMARGIN", new_y="NEXT")
    pdf.ln(1.5)


def _para(pdf: _Writer, p: Para) -> None:
    pdf.set_font(pdf.family, "I" if p.style == "muted" else "", 8.5)
    pdf.set_text_color(*TEXT.get(p.style, (30, 30, 30)))
    fill = FILL.get("fail" if p.style == "error" else "warn" if p.style == "note" else "", None)
    if fill:
        pdf.set_fill_color(*fill)
    pdf.multi_cell(0, 4.2, pdf.text_of(p.text), fill=bool(fill), new_x="LMARGIN", new_y="NEXT")
    pdf.set_text_color(0, 0, 0)
    pdf.set_fill_color(255, 255, 255)
    pdf.ln(1)


def _measure(pdf: _Writer, texts: list[str], style: str) -> tuple[float, float]:
    """(widest line, widest single word) of some texts, in mm, in the current font size."""
    pdf.set_font(pdf.family, style)
    lines = [line for text in texts for line in str(text).split("\n")]
    words = [word for line in lines for word in line.split()]
    width = max((pdf.get_string_width(pdf.text_of(x)) for x in lines), default=0.0)
    return width, max((pdf.get_string_width(pdf.text_of(x)) for x in words), default=0.0)


def _widths(pdf: _Writer, t: Table, pad: float) -> list[float]:
    """Column widths in mm: natural widths if they fit, else squeezed no narrower than the longest word."""
    natural, least = [], []
    for i, head in enumerate(t.header):
        cells = [r[i] for r in t.rows if i < len(r)]
        strong = [c.status in _STRONG for c in cells]
        bold = [c.text for c, b in zip(cells, strong) if b]
        plain = [c.text for c, b in zip(cells, strong) if not b] + [c.sub for c in cells if c.sub]
        plain_w, plain_word = _measure(pdf, plain, "")
        bold_w, bold_word = _measure(pdf, bold + [head], "B")
        natural.append(min(max(plain_w, bold_w), 70.0) + 2 * pad + 0.6)
        least.append(min(max(plain_word, bold_word), 45.0) + 2 * pad + 0.6)
    room = pdf.epw
    if sum(natural) <= room:
        return natural
    if sum(least) >= room:
        return [w * room / sum(least) for w in least]
    k = (room - sum(least)) / (sum(natural) - sum(least))
    return [a + (b - a) * k for a, b in zip(least, natural)]


def _table(pdf: _Writer, t: Table) -> None:
    if t.caption:
        pdf.set_font(pdf.family, "B", 8.5)
        pdf.multi_cell(0, 4.5, pdf.text_of(t.caption), new_x="LMARGIN", new_y="NEXT")
    if not t.rows:
        _para(pdf, Para("(none)", "muted"))
        return
    size, pad = (7 if len(t.header) > 6 else 7.5), 0.8
    pdf.set_font(pdf.family, "", size)
    widths = _widths(pdf, t, pad)
    width = min(sum(widths), pdf.epw - 0.01)
    pdf.set_font(pdf.family, "", size)
    with pdf.table(col_widths=widths, width=width, align="LEFT", text_align="LEFT", line_height=size * 0.45,
                   padding=pad, headings_style=FontFace(emphasis="B", fill_color=(235, 235, 235))) as table:
        row = table.row()
        for h in t.header:
            row.cell(pdf.text_of(h))
        for cells in t.rows:
            row = table.row()
            for c in cells[: len(t.header)]:
                text = c.text + (f"\n{c.sub}" if c.sub else "")
                emphasis = "B" if c.status in _STRONG else None
                row.cell(pdf.text_of(text), style=FontFace(emphasis=emphasis, fill_color=FILL.get(c.status)))
            for _ in range(len(t.header) - len(cells)):
                row.cell("")
    pdf.ln(3)


def _figure(pdf: _Writer, f: Figure) -> None:
    with Image.open(io.BytesIO(f.png)) as image:
        px_w, px_h = image.size
    w = min(pdf.epw * 0.75, px_w / 160 * 25.4)
    h = w * px_h / px_w
    if pdf.get_y() + h + 10 > pdf.page_break_trigger:
        pdf.add_page()
    pdf.image(io.BytesIO(f.png), x=pdf.l_margin + (pdf.epw - w) / 2, w=w, h=h)
    pdf.set_font(pdf.family, "I", 8)
    pdf.set_text_color(60, 60, 60)
    pdf.multi_cell(0, 4, pdf.text_of(f.caption), align="C", new_x="LMARGIN", new_y="NEXT")
    pdf.set_text_color(0, 0, 0)
    pdf.ln(2)


def render_pdf(doc: Document) -> bytes:
    pdf = _Writer(doc.title)
    pdf.set_title(doc.title)
    pdf.set_creator("taichi-rods reports")
    pdf.add_page()
    pdf.set_font(pdf.family, "B", 17)
    pdf.multi_cell(0, 8, pdf.text_of(doc.title), new_x="LMARGIN", new_y="NEXT")
    for line in doc.subtitle:
        _para(pdf, Para(line, "muted"))
    after_heading = False
    for block in doc.blocks:
        if isinstance(block, Heading):
            _heading(pdf, block, after_heading)
        elif isinstance(block, Para):
            _para(pdf, block)
        elif isinstance(block, Table):
            _table(pdf, block)
        elif isinstance(block, Figure):
            _figure(pdf, block)
        after_heading = isinstance(block, Heading)
    return bytes(pdf.output())
