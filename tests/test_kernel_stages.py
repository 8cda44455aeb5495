"""The fused kernel's named stages (taichi_rods/solver/kernels.py, and solver/stages.py for those
written once for both kernels), the grouping of its arguments, and the waveform parameter columns
it shares with waveforms.py."""
import ast
import re
from pathlib import Path

import pytest

from taichi_rods.solver import kernels, stages
from taichi_rods.model import waveforms as W

KERNELS = Path(kernels.__file__)
SHARED = Path(stages.__file__)

# the named stages of the step (docs/model.md points each equation of the paper at one of them)
STAGES = ("strains_and_internal_forces", "element_couples", "bending_and_twisting_couples", "slender_body_drag",
          "stokes_spheres", "joint_forces", "muscle_forces", "contact_forces", "pulse_train", "kinematic_update")


def _functions() -> dict[str, ast.FunctionDef]:
    out = {}
    for path in (SHARED, KERNELS):
        out.update({node.name: node for node in ast.parse(path.read_text()).body if isinstance(node, ast.FunctionDef)})
    return out


def _calls(node: ast.AST) -> set[str]:
    """Names called: f(...), and stages.f(...) for the shared stages; and names passed to a call
    (a kernel hands its waveform function to the stages as `drive`)."""
    calls = [n.func for n in ast.walk(node) if isinstance(n, ast.Call)]
    calls += [a for n in ast.walk(node) if isinstance(n, ast.Call) for a in n.args if isinstance(a, ast.Name)]
    return ({f.id for f in calls if isinstance(f, ast.Name)}
            | {f.attr for f in calls if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name)
               and f.value.id == "stages"})


def test_every_stage_is_a_ti_func_reached_from_the_kernel():
    funcs = _functions()
    reached, todo = set(), ["advance"]
    while todo:  # the ti.funcs the kernel calls, directly or through other stages
        for name in _calls(funcs[todo.pop()]) & set(funcs) - reached:
            reached.add(name)
            todo.append(name)
    for name in STAGES:
        assert [ast.unparse(d) for d in funcs[name].decorator_list] == ["ti.func"], name
        assert name in reached, name


def test_the_launch_groups_pass_every_kernel_argument_once():
    params = [a.arg for a in _functions()["advance"].args.args]
    state = ("x", "v", "q", "w", "status")
    groups = [kernels.Rods, kernels.Waveforms, kernels.Scratch, kernels.Samples, kernels.Parts]
    n_launch = 5  # n_steps, step0, dt, rec_every, rec_q
    n_features = 6  # constraints, point forces, spheres, joints, muscles, contacts
    assert len(params) == n_launch + len(state) + n_features * len(kernels.Feature._fields) + sum(
        len(g._fields) for g in groups) + 1  # and the features compiled in
    assert params[-1] == "present"
    assert params[n_launch + len(kernels.Rods._fields):][:len(state)] == list(state)


def test_waveform_kinds_and_columns_are_named_not_numbered_in_the_kernel():
    source = KERNELS.read_text()
    assert not re.search(r"kind\s*==\s*\d", source)
    assert "3.14159" not in source and "6.28318" not in source
    assert not re.search(r"\brow\[\d", source)  # parameter rows are read by column name


@pytest.mark.parametrize("wave, columns", [
    (W.Sine(2.0, 3.0, 0.5, 0.25), {W.AMPLITUDE: 2.0, W.FREQUENCY: 3.0, W.PHASE: 0.5, W.OFFSET: 0.25}),
    (W.Triangle(2.0, 3.0, 0.5, 0.25), {W.AMPLITUDE: 2.0, W.FREQUENCY: 3.0, W.PHASE: 0.5, W.OFFSET: 0.25}),
    (W.Tabulated(0.5, 0.1, (1.0, 2.0, 3.0)), {W.TABLE_START: 0.5, W.TABLE_STEP: 0.1, W.TABLE_COUNT: 3}),
    (W.GaussianPulseTrain(1.0, 2.0, 3.0, 4.0, n_pulses=5, start_s=6.0, ramp_s=7.0),
     {W.PULSE_REST: 1.0, W.PULSE_PEAK: 2.0, W.PULSE_FREQUENCY: 3.0, W.PULSE_WIDTH: 4.0, W.PULSE_COUNT: 5,
      W.PULSE_START: 6.0, W.PULSE_RAMP: 7.0}),
    (W.Zero(), {}),
])
def test_each_waveform_row_puts_its_parameters_in_the_named_columns(wave, columns):
    row = wave.params()
    kinds = {W.Sine: W.SINE, W.Triangle: W.TRIANGLE, W.Tabulated: W.TABLE, W.GaussianPulseTrain: W.PULSES,
             W.Zero: W.ZERO}
    assert row.shape == (W.N_PARAMS,) and row[W.KIND] == kinds[type(wave)]
    for column in range(1, W.N_PARAMS):
        assert row[column] == columns.get(column, 0.0), column


STEP_SOURCES = [Path(kernels.__file__).parent / name for name in ("kernels.py", "lanes.py", "stages.py", "residual.py")]


def _ti_funcs(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {node.name for node in tree.body if isinstance(node, ast.FunctionDef)
            and any(ast.unparse(d) == "ti.func" for d in node.decorator_list)}


def test_no_stage_is_defined_twice_across_the_kernels():
    """Each ti.func of the step is defined in one file only, a lane_ prefix counting as the same name."""
    seen: dict[str, str] = {}
    for path in STEP_SOURCES:
        for name in _ti_funcs(path):
            key = name.removeprefix("lane_")
            assert key not in seen, f"{name} in {path.name} and {seen[key]}"
            seen[key] = path.name
    # the stages both kernels run are in stages.py, and both kernels call them
    for stage in ("kinematic_update", "prescribed_values", "prescribed_rates", "damping_forces",
                  "strains_and_internal_forces", "bending_and_twisting_couples", "point_forces", "joint_forces",
                  "muscle_forces", "contact_forces", "dynamic_update", "stokes_spheres", "record"):
        assert seen[stage] == "stages.py", stage
        for path in STEP_SOURCES[:2]:
            assert f"stages.{stage}(" in path.read_text(), (stage, path.name)


def test_the_kernel_files_index_no_column_by_number():
    """Parameter and scratch columns are read by name (model/layouts.py, or a named constant):
    no subscript ends in an integer literal, apart from a waveform table's first sample."""
    for path in STEP_SOURCES[:3]:
        code = "\n".join(line.split("#")[0] for line in path.read_text().splitlines())
        tree = ast.parse(code)
        for node in ast.walk(tree):
            if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Tuple):
                last = node.slice.elts[-1]
                if isinstance(last, ast.Constant) and isinstance(last.value, int):
                    assert ast.unparse(node) == "tab[b, w, 0]", (path.name, ast.unparse(node))
