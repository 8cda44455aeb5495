"""The paper's numbers live in one file, taichi_rods/paper/paper_values.toml: the swimmer design's
defaults, the bench workloads and the validation cases all read it, and reading it leaves the
defaults the same floats, bit for bit, as the literals they replaced."""
import pytest

from taichi_rods.paper import values as paper_values
from taichi_rods.swimmer.design import FIELDS, SwimmerDesign
from taichi_rods_benchmarks import workloads as W
from taichi_rods_validation import paper

# the literals the defaults were before they were read from paper_values.toml
DESIGN_LITERALS = {
    "swimmer_drive_amplitude_m": 20e-6,
    "tail_thickness_m": 10e-6,
    "tail_width_m": 100e-6,
    "legs_thickness_m": 100e-6,
    "head_sphere_diameter_m": 1.0e-3,
    "muscle_rest_force_n": 17.5e-6,
    "muscle_peak_force_n": 7.64e-6,
    "muscle_frequency_hz": 4.2,
    "muscle_width_constant_1_per_s2": 556.0,
    "muscle_youngs_modulus_pa": 1.0e4,
    "muscle_density_kg_m3": 1060.0,
    "muscle_elements": 25,
    "contact_stiffness_kg_per_s2": 1.0e5,
    "contact_damping_kg_per_s": 1.0e-3,
    "material_pdms_youngs_modulus_pa": 1.7e6,
    "material_pdms_density_kg_m3": 965.0,
    "fluid_viscosity_pa_s": 1.15e-3,
    "fluid_density_kg_m3": 993.0,
    "run_duration_s": 35.0,
}
WORKLOAD_LITERALS = {"WIDTH_M": 100e-6, "THICKNESS_M": 10e-6, "E_PDMS_PA": 1.7e6, "DENSITY_KG_M3": 965.0,
                     "VISCOSITY_PA_S": 0.6e-3, "PAPER_DT_S": 1e-7, "PAPER_DURATION_S": 35.0}


def bits(x) -> str:
    return x.hex() if isinstance(x, float) else repr(x)


@pytest.mark.parametrize("name", list(DESIGN_LITERALS))
def test_design_defaults_are_the_same_floats_bit_for_bit(name):
    value, literal = getattr(SwimmerDesign(), name), DESIGN_LITERALS[name]
    assert type(value) is type(literal)
    assert bits(value) == bits(literal)


def test_every_paper_keyed_default_is_the_papers_value():
    keyed = [f for f in FIELDS if f.paper_key]
    assert {f.name for f in keyed} == set(DESIGN_LITERALS)
    for f in keyed:
        entry = paper_values.entry(f"inputs.{f.paper_key}")
        assert bits(f.default) == bits(type(f.default)(entry["value"])), f.name
        assert (f.unit or "1") == entry["unit"], f.name


@pytest.mark.parametrize("name", list(WORKLOAD_LITERALS))
def test_bench_workload_constants_are_the_same_floats_bit_for_bit(name):
    assert bits(getattr(W, name)) == bits(WORKLOAD_LITERALS[name])


def test_validation_reads_the_same_file_through_the_core_loader():
    assert paper.PAPER_VALUES_FILE == paper_values.PAPER_VALUES_FILE
    assert paper.PAPER_VALUES_FILE.parent.parts[-2:] == ("taichi_rods", "paper")
    assert paper.load_paper_values() is paper_values.load()
    assert paper.paper_value("muscle_peak_force") == paper_values.value("inputs.muscle_peak_force")
    assert paper.paper_value("leg_deflection") == paper_values.value("results.leg_deflection")
    assert paper.paper_entry("tail_width") is paper_values.entry("inputs.tail_width")


def test_an_unknown_key_is_refused_by_name():
    with pytest.raises(KeyError, match="inputs.no_such_value"):
        paper_values.value("inputs.no_such_value")
    with pytest.raises(KeyError, match="muscle_peak_force"):
        paper_values.value("muscle_peak_force")  # a key needs its section
    with pytest.raises(KeyError, match="no_such_value"):
        paper.paper_value("no_such_value")
