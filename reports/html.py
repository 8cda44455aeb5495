"""Rendering the report's blocks to one self-contained HTML page (inline CSS, base64 PNG figures)."""
from __future__ import annotations

import base64
from pathlib import Path

from jinja2 import Environment, FileSystemLoader, select_autoescape
from markupsafe import Markup, escape

from .fmt import defang
from .model import Document

TEMPLATES = Path(__file__).with_name("templates")


def _lines(text: str) -> Markup:
    return Markup("<br>").join(escape(part) for part in str(text).split("\n"))


def render_html(doc: Document) -> str:
    env = Environment(loader=FileSystemLoader(TEMPLATES), autoescape=select_autoescape(default=True),
                      trim_blocks=True, lstrip_blocks=True)
    env.filters["lines"] = _lines
    env.filters["b64"] = lambda data: base64.b64encode(data).decode("ascii")
    return defang(env.get_template("report.html.j2").render(doc=doc))
