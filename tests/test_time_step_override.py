"""`taichi-rods validate --dt-s`: every time step a case's profile sets is replaced, nothing else,
and bad values are refused before anything runs."""
from __future__ import annotations

import pytest
from click.testing import CliRunner

from taichi_rods.cli import main
from taichi_rods_validation.case import with_time_step
from taichi_rods_validation.runner import load_case


def test_every_time_step_setting_is_replaced_and_nothing_else():
    for name in ("frequency-response", "table-s3", "sperm-collapse"):
        paper = load_case(name).settings_for("paper")
        exact = with_time_step(paper, 2.5e-7)
        flat = lambda d, path=(): [x for k, v in d.items() for x in (flat(v, path + (k,)) if isinstance(v, dict)
                                                                         else [(path + (k,), v)])]
        before, after = dict(flat(paper)), dict(flat(exact))
        assert before.keys() == after.keys()
        changed = {p for p in before if before[p] != after[p]}
        assert changed and all(p[-1] in ("dt_s", "run_dt_s") for p in changed), name
        assert all(after[p] == 2.5e-7 for p in after if p[-1] in ("dt_s", "run_dt_s"))
        assert load_case(name).settings_for("paper") == paper  # the case's own settings are untouched


@pytest.mark.parametrize("value", ["0", "-1e-7", "nan", "1"])
def test_bad_time_steps_are_refused(tmp_path, value):
    res = CliRunner().invoke(main, ["validate", "--case", "table-s3", "--dt-s", value, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--dt-s" in res.output and "allowed range" in res.output, res.output
    assert not (tmp_path / "o").exists()
