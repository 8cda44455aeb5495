"""The report as a list of blocks, which the HTML and the PDF writers render alike."""
from __future__ import annotations

from dataclasses import dataclass, field

from .fmt import clean, full, num


@dataclass
class Cell:
    """One table cell: text, a status (pass/fail/missing/error/warn) and an optional second line."""

    text: str
    status: str = ""
    sub: str = ""
    title: str = ""

    def __post_init__(self) -> None:
        self.text, self.sub = clean(self.text), clean(self.sub)


@dataclass
class Heading:
    """A section (level 1) or a part of one (level 2); the Document numbers them (number)."""

    text: str
    level: int = 1
    anchor: str = ""
    new_page: bool = False
    kind: str = "heading"
    number: str = ""

    def __post_init__(self) -> None:
        self.text = clean(self.text)

    @property
    def label(self) -> str:
        """The heading as shown: '2. Cases', '2.1 table-s3: PASSED'."""
        return f"{self.number} {self.text}" if self.number else self.text


@dataclass
class Para:
    """A paragraph; style is '', 'note' (stands out), 'error' or 'muted'."""

    text: str
    style: str = ""
    kind: str = "para"

    def __post_init__(self) -> None:
        self.text = clean(self.text)


@dataclass
class Table:
    header: list[str]
    rows: list[list[Cell]]
    caption: str = ""
    css: str = ""
    kind: str = "table"

    def __post_init__(self) -> None:
        self.header, self.caption = [clean(h) for h in self.header], clean(self.caption)
        self.rows = [[c if isinstance(c, Cell) else Cell(c) for c in row] for row in self.rows]


@dataclass
class Figure:
    png: bytes
    caption: str
    kind: str = "figure"

    def __post_init__(self) -> None:
        self.caption = clean(self.caption)


@dataclass
class Document:
    title: str
    subtitle: list[str]
    blocks: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self.title, self.subtitle = clean(self.title), [clean(line) for line in self.subtitle]
        number_headings(self.blocks)

    @property
    def toc(self) -> list[tuple[Heading, list[Heading]]]:
        """The contents: each section with the parts nested under it."""
        out: list[tuple[Heading, list[Heading]]] = []
        for h in (b for b in self.blocks if b.kind == "heading"):
            if h.level == 1 or not out:
                out.append((h, []))
            elif h.level == 2:
                out[-1][1].append(h)
        return out


def number_headings(blocks: list) -> None:
    """Sections count 1., 2., 3., ...; the parts of section n count n.1, n.2, ..."""
    section = part = 0
    for h in (b for b in blocks if getattr(b, "kind", "") == "heading"):
        if h.level == 1:
            section, part = section + 1, 0
            h.number = f"{section}."
        elif h.level == 2:
            part += 1
            h.number = f"{section}.{part}" if section else f"{part}."


def flatten(value, prefix: str = "") -> dict:
    """Nested dicts as one level, keys joined with '.'."""
    if not isinstance(value, dict):
        return {prefix or "value": value}
    out: dict = {}
    for key, item in value.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        out.update(flatten(item, name) if isinstance(item, dict) and item else {name: item})
    return out


def kv_table(pairs, caption: str = "") -> Table:
    """A two-column key/value table (nested dicts flattened)."""
    rows = [[Cell(k), Cell(num(v), title=full(v))] for k, v in flatten(pairs).items()]
    return Table(["key", "value"], rows, caption)
