"""The README and the documentation: the README stays short and for users, its two tables and the
generated pages are what their generators write, its Python example runs, and every pointer from
the docs into the code resolves."""
from __future__ import annotations

import importlib
import json
import re
from pathlib import Path

import numpy as np
import pytest

from taichi_rods_reports import docs_pages, readme_tables
from taichi_rods_validation.catalog import CASES

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
QUICK_START = (
    "python3.11 -m venv .venv && . .venv/bin/activate && pip install -e . && taichi-rods validate --out results; "
    "taichi-rods report --results results",
    'python3.11 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && python -m pytest -q',
)


def readme() -> str:
    return README.read_text(encoding="utf-8")


def test_the_readme_is_short_and_holds_no_history():
    text = readme()
    assert len(text.encode("utf-8")) <= 12 * 1024
    words = re.findall(r"[0-9A-Za-z]+", text)
    hashes = [w for w in words if re.fullmatch(r"[0-9a-f]{7,40}", w) and re.search(r"[a-f]", w) and re.search(r"\d", w)]
    assert not hashes
    assert not re.search(r"\bVMs?\b", text)
    assert not re.search(r"\b20\d\d-[01]\d-[0-3]\d\b", text)  # no dates of runs


def test_the_readme_names_the_quick_start_the_extras_and_the_development_loop():
    text = readme()
    for command in QUICK_START:
        assert f"```bash\n{command}\n```" in text
    for extra in ("[dask]", "[quadrants]", "[docs]"):
        assert extra in text
    assert 'python -m pytest -m "not slow"' in text.split("## Development", 1)[1]
    for command in ("simulate", "sweep", "validate", "report", "bench", "drift-correct"):
        assert f"taichi-rods {command} " in text
    for equation in ("S1", "S2", "S3", "S4", "S5", "S6", "S7", "S8", "S9", "S10"):
        assert re.search(rf"\| [^|]*\b{equation}\b[^|]* \|", text.split("## What is modelled", 1)[1]), equation


def test_the_readme_tables_are_what_the_generator_writes():
    text = readme()
    assert readme_tables.fill(text, readme_tables.tables()) == text
    assert readme_tables.main(["--check"]) == 0


def test_the_generator_shows_a_failing_check_and_refuses_a_readme_without_markers(tmp_path):
    case = json.loads((readme_tables.SNAPSHOT / "table-s3.json").read_text())
    case["checks"][0].update(passed=False, rel_error=0.5)
    (tmp_path / "table-s3.json").write_text(json.dumps(case))
    table = readme_tables.validation_table(tmp_path)
    assert table.startswith(f"{len(case['checks']) - 1} of {len(case['checks'])} checks pass in 1 of the "
                            f"{len(CASES)} cases")
    assert "| **no** |" in table and "50% off" in table
    with pytest.raises(ValueError, match="needs exactly one"):
        readme_tables.fill("# no markers\n", {"validation": table})


def test_the_readme_python_example_runs():
    code = readme().split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.splitlines()) <= 20
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - the README's own example
    tips = scope["tip_z_m"]
    assert tips.shape[0] == 3 and np.all(np.isfinite(tips))
    heave = np.abs(tips).max(axis=1)
    assert np.all(heave > 1e-6) and np.all(heave < 1e-4)  # each base heaves 10 um: the tips follow


def test_the_generated_pages_are_current():
    for path, text in docs_pages.pages().items():
        assert path.read_text(encoding="utf-8") == text, f"{path}: run python -m taichi_rods_reports.docs_pages"


def test_the_design_file_page_lists_every_field():
    from taichi_rods.swimmer.design import FIELDS

    page = (ROOT / "docs" / "design-file.md").read_text(encoding="utf-8")
    for field in FIELDS:
        assert f"`{field.toml_name}`" in page


def _resolve(dotted: str):
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for name in parts[cut:]:
            obj = getattr(obj, name)
        return obj
    raise ModuleNotFoundError(dotted)


def test_every_pointer_from_the_docs_into_the_code_resolves():
    targets = []
    for page in (ROOT / "docs").glob("*.md"):
        targets += re.findall(r"^::: ([\w.]+)$", page.read_text(encoding="utf-8"), re.M)
    model = readme().split("## What is modelled", 1)[1].split("##", 1)[0]
    targets += [f"taichi_rods.{name}" for name in re.findall(r"`(\w+\.\w+(?:\.\w+)?)`", model)]
    assert len(targets) > 20
    for dotted in targets:
        assert _resolve(dotted) is not None, dotted


def test_every_page_of_the_nav_exists_and_every_page_is_in_the_nav():
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    nav = re.findall(r"^  - [^:]+: ([\w/.-]+\.md)$", config, re.M)
    assert nav and all((ROOT / "docs" / page).exists() for page in nav)
    hand_written = {p.name for p in (ROOT / "docs").glob("*.md")}
    assert hand_written <= set(nav)
