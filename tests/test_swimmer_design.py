"""The swimmer design file: paper defaults, TOML parsing, round trip, and every refusal path."""
import dataclasses
import tomllib

import pytest

from taichi_rods.errors import InputError
from taichi_rods.swimmer.design import FIELDS, SECTIONS, SwimmerDesign, describe_fields


def test_defaults_are_the_paper_two_tail_swimmer():
    d = SwimmerDesign()
    assert d.swimmer_model == "reduced"
    assert d.swimmer_tail_count == 2
    assert d.tail_length_m == 1.0e-3
    assert d.tail_thickness_m == 10e-6
    assert d.tail_elements == 20
    assert d.legs_length_m == 0.481e-3
    assert d.muscle_rest_force_n == 17.5e-6
    assert d.muscle_peak_force_n == 7.64e-6
    assert d.muscle_frequency_hz == 4.2
    assert d.muscle_width_constant_1_per_s2 == 556.0
    assert d.contact_stiffness_kg_per_s2 == 1.0e5
    assert d.material_pdms_youngs_modulus_pa == 1.7e6
    assert d.fluid_viscosity_pa_s == 1.15e-3
    assert d.run_duration_s == 35.0
    assert d.run_dt_s == 0.0
    assert d.run_integrator == "verlet" and d.run_implicit_steps_per_period == 200
    assert d.swimmer_base_motion == "leg-tip"
    assert d.swimmer_drive_amplitude_m == 20e-6 and d.swimmer_drive_waveform == "sine"
    assert len(dataclasses.fields(SwimmerDesign)) == len(FIELDS) == 41


def test_default_leg_length_gives_20_um_under_peak_force():
    d = SwimmerDesign()
    inertia = d.legs_width_m * d.legs_thickness_m**3 / 12
    length = (3 * d.material_pdms_youngs_modulus_pa * inertia * 20e-6 / d.muscle_peak_force_n) ** (1 / 3)
    assert length == pytest.approx(d.legs_length_m, rel=1e-3)


def test_keyword_construction_and_frozen():
    d = SwimmerDesign(tail_length_m=2e-3, swimmer_tail_count=1)
    assert d.tail_length_m == 2e-3 and d.swimmer_tail_count == 1
    assert d.tail_width_m == 100e-6
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.tail_length_m = 3e-3


def test_from_toml_overrides_only_the_given_fields(tmp_path):
    path = tmp_path / "design.toml"
    path.write_text('[swimmer]\nmodel = "full"\n\n[tail]\nlength_m = 2e-3\nelements = 40\n'
                    "\n[run]\nduration_s = 10\n")
    d = SwimmerDesign.from_toml(path)
    assert d.swimmer_model == "full"
    assert d.tail_length_m == 2e-3 and d.tail_elements == 40
    assert d.run_duration_s == 10.0 and isinstance(d.run_duration_s, float)
    expected = SwimmerDesign(swimmer_model="full", tail_length_m=2e-3, tail_elements=40, run_duration_s=10.0)
    assert d == expected
    assert d != SwimmerDesign()


def test_empty_file_gives_defaults(tmp_path):
    path = tmp_path / "empty.toml"
    path.write_text("")
    assert SwimmerDesign.from_toml(path) == SwimmerDesign()


def test_round_trip_to_toml_and_to_dict(tmp_path):
    d = SwimmerDesign(swimmer_model="full", tail_opening_angle_deg=-12.5, muscle_cross_section_m2=3.3e-9,
                      run_records_per_period=17, fluid_viscosity_pa_s=1.0 / 3.0)
    text = d.to_toml()
    assert SwimmerDesign.from_dict(tomllib.loads(text)) == d
    path = tmp_path / "out.toml"
    path.write_text(text)
    assert SwimmerDesign.from_toml(path) == d
    nested = d.to_dict()
    assert list(nested) == list(SECTIONS)
    assert nested["tail"]["opening_angle_deg"] == -12.5
    assert sum(len(t) for t in nested.values()) == len(FIELDS)
    assert SwimmerDesign.from_dict(nested) == d


def test_describe_fields_lists_every_field():
    table = describe_fields()
    lines = table.strip().splitlines()
    assert lines[0] == "| field | unit | default | allowed | meaning |"
    assert len(lines) == 2 + len(FIELDS)
    assert "`tail.length_m`" in table and "0.0001..0.02" in table
    assert "'reduced', 'full'" in table


def test_unknown_section(tmp_path):
    with pytest.raises(InputError, match=r"\[tails\].*unknown section.*tail, legs"):
        SwimmerDesign.from_dict({"tails": {"length_m": 1e-3}})
    path = tmp_path / "bad_section.toml"
    path.write_text("[wings]\nspan_m = 1.0\n")
    with pytest.raises(InputError, match=r"bad_section\.toml.*\[wings\]"):
        SwimmerDesign.from_toml(path)


def test_unknown_key_names_it_and_the_known_fields():
    with pytest.raises(InputError, match=r"tail\.lenght_m: unknown field; known fields of \[tail\]: "
                                         r"length_m, thickness_m"):
        SwimmerDesign.from_dict({"tail": {"lenght_m": 1e-3}})


def test_section_that_is_not_a_table():
    with pytest.raises(InputError, match=r"\[tail\]: expected a table"):
        SwimmerDesign.from_dict({"tail": 1.0e-3})


def test_out_of_range_float_names_field_and_range():
    with pytest.raises(InputError, match=r"tail\.length_m: got 5\.0 m; allowed range 0\.0001\.\.0\.02 m"):
        SwimmerDesign(tail_length_m=5.0)
    with pytest.raises(InputError, match=r"tail\.opening_angle_deg: got -61\.0 deg; allowed range -60\.0\.\.60\.0"):
        SwimmerDesign.from_dict({"tail": {"opening_angle_deg": -61.0}})
    with pytest.raises(InputError, match=r"muscle\.rest_force_n: got -1e-06 N"):
        SwimmerDesign(muscle_rest_force_n=-1e-6)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_is_refused(value):
    with pytest.raises(InputError, match=r"fluid\.viscosity_pa_s: got (nan|inf|-inf) Pa s; allowed range"):
        SwimmerDesign(fluid_viscosity_pa_s=value)


def test_nan_from_toml_is_refused():
    with pytest.raises(InputError, match=r"muscle\.frequency_hz: got nan"):
        SwimmerDesign.from_dict(tomllib.loads("[muscle]\nfrequency_hz = nan\n"))


def test_string_for_a_float():
    with pytest.raises(InputError, match=r"tail\.length_m: got '1e-3' \(str\).*allowed range 0\.0001\.\.0\.02 m"):
        SwimmerDesign.from_dict({"tail": {"length_m": "1e-3"}})


def test_bool_for_a_float():
    with pytest.raises(InputError, match=r"run\.duration_s: got True"):
        SwimmerDesign(run_duration_s=True)


def test_float_for_an_int():
    with pytest.raises(InputError, match=r"tail\.elements: got 2\.5; allowed: an integer in 4\.\.400"):
        SwimmerDesign(tail_elements=2.5)
    with pytest.raises(InputError, match=r"tail\.elements: got 20\.0; allowed: an integer in 4\.\.400"):
        SwimmerDesign.from_dict({"tail": {"elements": 20.0}})


def test_bool_for_an_int():
    with pytest.raises(InputError, match=r"muscle\.rods: got True; allowed: an integer in 1\.\.8"):
        SwimmerDesign.from_dict({"muscle": {"rods": True}})


def test_out_of_range_int():
    with pytest.raises(InputError, match=r"legs\.elements: got 1; allowed: an integer in 2\.\.200"):
        SwimmerDesign(legs_elements=1)


def test_bad_model_choice():
    with pytest.raises(InputError, match=r"swimmer\.model: got 'fast'; allowed: 'reduced', 'full'"):
        SwimmerDesign.from_dict({"swimmer": {"model": "fast"}})


def test_bad_tail_count():
    with pytest.raises(InputError, match=r"swimmer\.tail_count: got 3; allowed: an integer in 1\.\.2"):
        SwimmerDesign(swimmer_tail_count=3)


def test_syntax_error_names_the_file(tmp_path):
    path = tmp_path / "broken_design.toml"
    path.write_text("[tail]\nlength_m = = 1e-3\n")
    with pytest.raises(InputError, match=r"broken_design\.toml: TOML syntax error: .*line 2"):
        SwimmerDesign.from_toml(path)


def test_missing_file_names_the_path(tmp_path):
    path = tmp_path / "nowhere.toml"
    with pytest.raises(InputError, match=r"nowhere\.toml: design file not found"):
        SwimmerDesign.from_toml(path)


def test_replace_validates_and_copies():
    base = SwimmerDesign()
    longer = base.replace(tail_length_m=3e-3, tail_elements=30)
    assert longer.tail_length_m == 3e-3 and longer.tail_elements == 30
    assert base.tail_length_m == 1e-3
    assert longer.legs_length_m == base.legs_length_m
    with pytest.raises(InputError, match=r"tail\.length_m: got 1\.0 m; allowed range"):
        base.replace(tail_length_m=1.0)
    with pytest.raises(InputError, match=r"tail_lenght_m: unknown field"):
        base.replace(tail_lenght_m=1e-3)
    zero_dt = base.replace(run_dt_s=0).run_dt_s
    assert zero_dt == 0.0 and isinstance(zero_dt, float)
