"""Turning values into short display strings, and times into datetimes."""
from __future__ import annotations

import math
import re
from datetime import datetime, timezone

DASH = "—"
_URL = re.compile(r"(?i)\b(https?)://")
# Result files may word a bar after where it was first written down ("issue bar", "Bar (from the
# issue)"); the report speaks as the project: an acceptance bar is the project's own pass mark.
_FROM_ISSUE = re.compile(r"\s*\((?:as )?(?:set |given )?(?:in|from|by) the issue\)", re.I)
_ISSUE_BAR = re.compile(r"\b(i)ssue(?:'s)? (bars?)\b", re.I)


def defang(text: str) -> str:
    """Break URLs (http://x -> http[:]//x) so the report never holds a link to the outside."""
    return _URL.sub(r"\1[:]//", text)


def voice(text: str) -> str:
    """Text as the project says it: 'issue bar' -> 'acceptance bar', '(from the issue)' dropped."""
    text = _FROM_ISSUE.sub("", text)
    return _ISSUE_BAR.sub(lambda m: ("A" if m.group(1) == "I" else "a") + "cceptance " + m.group(2), text)


def clean(text) -> str:
    """What the report shows of any text: in the project's voice, with URLs broken."""
    return defang(voice(str(text)))


def num(value, digits: int = 4) -> str:
    """A compact display string for a number (or anything else a JSON field may hold)."""
    if value is None:
        return DASH
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:.{digits}g}"
    if isinstance(value, (list, tuple)):
        return ", ".join(num(v, digits) for v in value)
    if isinstance(value, dict):
        return ", ".join(f"{k}={num(v, digits)}" for k, v in value.items())
    return str(value)


def full(value) -> str:
    """The full-precision form of a number (for hover titles); empty for non-numbers."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return ""
    return repr(value)


def seconds(value) -> str:
    """A wall time in seconds, e.g. '12.3 s'."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return num(value)
    return f"{value:.1f} s" if value < 600 else f"{value:.0f} s ({value / 60:.1f} min)"


def parse_utc(text) -> datetime | None:
    """An ISO-8601 timestamp as an aware datetime (naive ones taken as UTC); None if unreadable."""
    if not isinstance(text, str):
        return None
    try:
        when = datetime.fromisoformat(text.strip())
    except ValueError:
        return None
    return when if when.tzinfo else when.replace(tzinfo=timezone.utc)


def slug(text: str) -> str:
    """An HTML anchor for a heading."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
