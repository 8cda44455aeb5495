"""The time-to-the-answer bench (benchmarks/time_to_answer.py): which run is each code's answer."""
from taichi_rods_benchmarks.time_to_answer import ACCURACY, mark_answers


def rows(implicit_values, verlet_value=1.0):
    out = [{"code": "taichi_rods", "integrator": "verlet", "value": verlet_value, "wall_s": 50.0}]
    out += [{"code": "taichi_rods", "integrator": "implicit", "steps_per_period": n, "value": v, "wall_s": n / 100}
            for n, v in zip((25, 50, 100), implicit_values)]
    return out + [{"code": "pyelastica", "integrator": "verlet", "value": verlet_value, "wall_s": 300.0}]


def test_the_implicit_answer_is_its_coarsest_step_within_the_accuracy():
    table = rows([1.0 + 3 * ACCURACY, 1.0 + 0.5 * ACCURACY, 1.0])
    answer = mark_answers(table, 1.0)
    assert answer["steps_per_period"] == 50 and answer["within_accuracy"]
    assert [r["answer"] for r in table] == [True, False, True, False, True]
    assert [r["within_accuracy"] for r in table] == [True, False, True, True, True]


def test_without_a_step_within_the_accuracy_the_finest_is_named_and_is_not_within():
    table = rows([1.1, 1.05, 1.02])
    answer = mark_answers(table, 1.0)
    assert answer["steps_per_period"] == 100 and not answer["within_accuracy"]
