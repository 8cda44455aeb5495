"""One biohybrid swimmer design (Aydin et al., PNAS 2019): a PDMS scaffold with a head, two legs,
one or two tails and a muscle strip between the legs, read from a sectioned TOML file, validated
field by field and written back. All values are SI with the unit in the key name; every field is
optional and defaults to the paper's two-tail swimmer.

The TOML sections map to flat attributes named ``<section>_<key>`` (``[tail] length_m`` is
``SwimmerDesign.tail_length_m``). ``FIELDS`` below is the single description of every field
(unit, default, allowed range or choices, meaning); the validation, the class docstring and
``describe_fields()`` (the Markdown table of docs/design-file.md) are all generated from it. A default
that is one of the paper's numbers is read from taichi_rods/paper/paper_values.toml, and its field
names the entry (``Field.paper_key``).

The default leg length is chosen so that F_peak = 7.64 uN at the tip of a 100 x 100 um PDMS
cantilever deflects it by delta = 20 um: L = (3 E I delta / F)^(1/3) with I = b h^3 / 12.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import struct
import tomllib
from pathlib import Path
from typing import Any, Mapping, NamedTuple

from ..paper import values as paper_values
from ..errors import InputError, shown


class Field(NamedTuple):
    section: str
    key: str
    unit: str          # "" for integers and strings
    default: Any       # its type (str, int or float) is the field's type
    allowed: tuple     # (low, high) inclusive for numbers; the choices for strings
    meaning: str
    paper_key: str | None = None  # the [inputs] entry of paper_values.toml the default is, if any

    @property
    def name(self) -> str:
        """The flat attribute name, e.g. ``tail_length_m``."""
        return f"{self.section}_{self.key}"

    @property
    def toml_name(self) -> str:
        """The dotted TOML name, e.g. ``tail.length_m``."""
        return f"{self.section}.{self.key}"

    def allowed_text(self) -> str:
        if isinstance(self.default, str):
            return ", ".join(repr(c) for c in self.allowed)
        lo, hi = self.allowed
        if isinstance(self.default, int):
            return f"an integer in {lo}..{hi}"
        return f"{lo!r}..{hi!r}" + (f" {self.unit}" if self.unit else "")


F = Field


def P(section: str, key: str, unit: str, paper_key: str, allowed: tuple, meaning: str, kind: type = float) -> Field:
    """A field whose default is the paper's value of [inputs.<paper_key>] in paper_values.toml."""
    return Field(section, key, unit, kind(paper_values.value(f"inputs.{paper_key}")), allowed, meaning, paper_key)


FIELDS: tuple[Field, ...] = (
    F("swimmer", "model", "", "reduced", ("reduced", "full"),
      "reduced: tail bases follow the leg-tip motion of a cantilever leg; full: muscle rods, legs, contact"),
    F("swimmer", "tail_count", "", 2, (1, 2), "number of tails"),
    F("swimmer", "base_motion", "", "leg-tip", ("leg-tip", "heave-only", "displacement"),
      "reduced model: tail bases move and turn as the muscle-loaded leg tips do (leg-tip), only move "
      "(heave-only), or follow a prescribed displacement (displacement: swimmer.drive_*, the paper's S10 input)"),
    P("swimmer", "drive_amplitude_m", "m", "tail_base_displacement", (0.0, 1e-3),
      "base_motion displacement: amplitude of each tail base's displacement relative to the head, in the plane "
      "and across the tail, at the contraction frequency; the base angle is held to the head"),
    F("swimmer", "drive_waveform", "", "sine", ("sine", "triangle"),
      "base_motion displacement: shape of the base displacement (both symmetric about the rest position)"),
    F("tail", "length_m", "m", 1.0e-3, (1e-4, 2e-2), "tail length"),
    P("tail", "thickness_m", "m", "tail_thickness", (1e-6, 1e-4), "in-plane thickness, the bending direction"),
    P("tail", "width_m", "m", "tail_width", (1e-6, 1e-3), "out-of-plane width"),
    F("tail", "opening_angle_deg", "deg", 0.0, (-60.0, 60.0),
      "angle of each tail away from the swimming axis, outward positive"),
    F("tail", "elements", "", 20, (4, 400), "elements per tail"),
    F("legs", "length_m", "m", 0.481e-3, (1e-4, 5e-3),
      f"free length from the head to the leg tip; {paper_values.value('inputs.muscle_peak_force') * 1e6:g} uN at "
      f"the tip gives {paper_values.value('results.leg_deflection') * 1e6:g} um"),
    P("legs", "thickness_m", "m", "leg_thickness", (1e-6, 1e-3), "leg thickness, the bending direction"),
    F("legs", "width_m", "m", 100e-6, (1e-6, 1e-3), "leg width, out of plane"),
    F("legs", "elements", "", 8, (2, 200), "elements per leg"),
    F("head", "width_m", "m", 1.0e-3, (1e-4, 1e-2), "distance between the two legs"),
    F("head", "depth_m", "m", 1.0e-3, (1e-5, 1e-2), "in-plane size along the swimming axis"),
    F("head", "thickness_m", "m", 100e-6, (1e-6, 1e-3), "head thickness"),
    P("head", "sphere_diameter_m", "m", "head_sphere_diameter", (1e-5, 1e-2),
      "diameter of the drag sphere of Eq. S9"),
    F("head", "elements", "", 4, (2, 100), "elements across the head"),
    P("muscle", "rest_force_n", "N", "muscle_rest_force", (0.0, 1e-3), "F_rest of Eq. S6"),
    P("muscle", "peak_force_n", "N", "muscle_peak_force", (0.0, 1e-3), "F_peak of Eq. S6"),
    P("muscle", "frequency_hz", "Hz", "contraction_frequency", (0.01, 100.0), "contraction frequency f of Eq. S6"),
    P("muscle", "width_constant_1_per_s2", "1/s^2", "contraction_width_constant", (1.0, 1e6),
      "pulse width constant C of Eq. S6"),
    P("muscle", "youngs_modulus_pa", "Pa", "muscle_youngs_modulus", (1.0, 1e9), "E_m of Eq. S5"),
    P("muscle", "density_kg_m3", "kg/m^3", "muscle_density", (1.0, 1e5), "muscle density"),
    F("muscle", "cross_section_m2", "m^2", 1.0e-7, (1e-12, 1e-5), "A0 of Eq. S5, whole bundle"),
    F("muscle", "rods", "", 2, (1, 8), "rods in the bundle"),
    P("muscle", "elements", "", "muscle_elements", (2, 400), "elements per muscle rod", int),
    F("muscle", "ramp_s", "s", 0.05, (0.0, 10.0), "the rest tension is ramped in smoothly over this time"),
    P("contact", "stiffness_kg_per_s2", "kg/s^2", "contact_stiffness", (0.0, 1e9), "k of Eq. S7"),
    P("contact", "damping_kg_per_s", "kg/s", "contact_damping", (0.0, 1e3), "gamma of Eq. S7"),
    P("material", "pdms_youngs_modulus_pa", "Pa", "pdms_youngs_modulus", (1.0, 1e12), "PDMS Young's modulus"),
    P("material", "pdms_density_kg_m3", "kg/m^3", "pdms_density", (1.0, 1e5), "PDMS density"),
    P("fluid", "viscosity_pa_s", "Pa s", "viscosity_experiment", (1e-6, 1e3), "dynamic viscosity"),
    P("fluid", "density_kg_m3", "kg/m^3", "fluid_density", (1.0, 1e5), "fluid density, used only for Re_f"),
    P("run", "duration_s", "s", "total_time", (1e-6, 1e5), "simulated time"),
    F("run", "integrator", "", "verlet", ("verlet", "implicit"),
      "position Verlet (the paper's scheme), or implicit BDF2 with Newton's method (steps set by the motion)"),
    F("run", "dt_s", "s", 0.0, (0.0, 1e-3), "time step; 0 means 0.9 x the solver's stable time step estimate "
      "(Verlet) or one contraction period / run.implicit_steps_per_period (implicit)"),
    F("run", "implicit_steps_per_period", "", 200, (8, 100000),
      "implicit steps per contraction period where run.dt_s is 0"),
    F("run", "records_per_period", "", 40, (4, 10000), "records per contraction period"),
    F("run", "steady_start_periods", "", 2.0, (0.0, 1e5),
      "the velocity fit starts this many contraction periods in"),
)
del F, P

SECTIONS: tuple[str, ...] = tuple(dict.fromkeys(f.section for f in FIELDS))
_BY_NAME = {f.name: f for f in FIELDS}


def describe_fields() -> str:
    """A Markdown table of every field: field, unit, default, allowed, meaning."""
    rows = ["| field | unit | default | allowed | meaning |", "|---|---|---|---|---|"]
    for f in FIELDS:
        allowed = f.allowed_text().replace(f" {f.unit}", "") if f.unit else f.allowed_text()
        rows.append(f"| `{f.toml_name}` | {f.unit or '-'} | {f.default!r} | {allowed} | {f.meaning} |")
    return "\n".join(rows) + "\n"


def _checked(f: Field, value: Any) -> Any:
    """Return value converted to the field's type, or raise InputError naming the field."""
    if isinstance(f.default, str):
        if isinstance(value, str) and value in f.allowed:
            return value
        raise InputError(f"{f.toml_name}: got {shown(value)}; allowed: {f.allowed_text()}")
    lo, hi = f.allowed
    if isinstance(f.default, int):
        if isinstance(value, numbers.Integral) and not isinstance(value, bool) and lo <= value <= hi:
            return int(value)
        raise InputError(f"{f.toml_name}: got {shown(value)}; allowed: {f.allowed_text()}")
    unit = f" {f.unit}" if f.unit else ""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise InputError(f"{f.toml_name}: got {shown(value)} ({type(value).__name__}), expected a number; "
                         f"allowed range {f.allowed_text()}")
    try:
        value = float(value)
    except OverflowError:  # an integer beyond float's range
        raise InputError(f"{f.toml_name}: got {shown(value)}{unit}; allowed range {f.allowed_text()}") from None
    if _subnormal(value):  # where the CPU flushes subnormals to zero, 5e-324 > 0 is False
        raise InputError(f"{f.toml_name}: got {value!r}{unit}, a subnormal number; allowed range {f.allowed_text()}")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise InputError(f"{f.toml_name}: got {value!r}{unit}; allowed range {f.allowed_text()}")
    return value


def _subnormal(value: float) -> bool:
    """Whether value is a nonzero float below 2.2e-308, judged from its bits (floating-point
    comparisons of such values are unreliable where the CPU flushes subnormals to zero)."""
    bits = struct.unpack("<Q", struct.pack("<d", value))[0]
    return (bits >> 52) & 0x7FF == 0 and bits & ((1 << 52) - 1) != 0


def field_named(toml_name: str) -> Field:
    """The field of a dotted TOML name (``tail.length_m``); an unknown one is an InputError worded
    as the loader words it (the known sections, or the known fields of the section)."""
    section, dot, key = str(toml_name).partition(".")
    if section not in SECTIONS:
        if not dot:
            raise InputError(f"{shown(toml_name, quote=False)}: expected SECTION.FIELD, e.g. tail.length_m; "
                             f"known sections: {', '.join(SECTIONS)}")
        raise InputError(f"[{shown(section, quote=False)}]: unknown section; known sections: {', '.join(SECTIONS)}")
    f = _BY_NAME.get(f"{section}_{key}")
    if f is None:
        known = ", ".join(f.key for f in FIELDS if f.section == section)
        raise InputError(f"{section}.{shown(key, quote=False)}: unknown field; known fields of [{section}]: {known}")
    return f


def check_field(toml_name: str, value: Any, label: str | None = None) -> Any:
    """Validate one value against a field's type and range (e.g. a command-line override, named
    `label` in the message)."""
    f = _BY_NAME[toml_name.replace(".", "_", 1)]
    try:
        return _checked(f, value)
    except InputError as exc:
        if label is None:
            raise
        raise InputError(label + str(exc).removeprefix(f.toml_name)) from None


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(value)  # int, or a finite float: Python's repr is valid TOML


class _DesignMethods:
    """Methods of SwimmerDesign; the fields themselves are generated from FIELDS."""

    def __post_init__(self) -> None:
        for f in FIELDS:
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name)))
        if self.swimmer_model == "full" and self.swimmer_base_motion == "displacement":
            raise InputError("swimmer.base_motion: 'displacement' drives the reduced model's tail bases; the full "
                             "model is driven by its muscle (use swimmer.model = 'reduced', or base_motion 'leg-tip')")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SwimmerDesign":
        """Build a design from a nested dict (section -> key -> value) as parsed from TOML."""
        if not isinstance(data, Mapping):
            raise InputError(f"design: expected a table of sections, got {type(data).__name__}")
        flat: dict[str, Any] = {}
        for section, table in data.items():
            if section not in SECTIONS:
                raise InputError(f"[{shown(section, quote=False)}]: unknown section; known sections: {', '.join(SECTIONS)}")
            if not isinstance(table, Mapping):
                raise InputError(f"[{section}]: expected a table, got {shown(table)} ({type(table).__name__})")
            for key, value in table.items():
                flat[field_named(f"{section}.{key}").name] = value
        return cls(**flat)

    @classmethod
    def from_toml(cls, path: str | Path) -> "SwimmerDesign":
        """Read and validate a design file; every error is an InputError naming the file."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise InputError(f"{path}: design file not found") from None
        except OSError as exc:
            raise InputError(f"{path}: cannot read design file: {exc}") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: TOML syntax error: {exc}") from None
        except RecursionError:
            raise InputError(f"{path}: TOML nested too deeply to read (a design has two levels: "
                             "[section] and key)") from None
        try:
            return cls.from_dict(data)
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every field as a nested dict: section -> key -> value."""
        out: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
        for f in FIELDS:
            out[f.section][f.key] = getattr(self, f.name)
        return out

    def to_toml(self) -> str:
        """Every field as TOML text that from_toml / from_dict reads back to an equal design."""
        blocks = []
        for section, table in self.to_dict().items():
            lines = [f"[{section}]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items()]
            blocks.append("\n".join(lines))
        return "\n\n".join(blocks) + "\n"

    def replace(self, **changes: Any) -> "SwimmerDesign":
        """A validated copy with some flat fields changed, e.g. replace(tail_length_m=2e-3)."""
        unknown = sorted(set(changes) - set(_BY_NAME))
        if unknown:
            raise InputError(f"{shown(unknown[0], quote=False)}: unknown field; known fields: {', '.join(_BY_NAME)}")
        return dataclasses.replace(self, **changes)


SwimmerDesign = dataclasses.make_dataclass(
    "SwimmerDesign",
    [(f.name, type(f.default), dataclasses.field(default=f.default)) for f in FIELDS],
    bases=(_DesignMethods,), frozen=True, kw_only=True)
SwimmerDesign.__module__ = __name__
SwimmerDesign.__doc__ = (
    "One swimmer design as flat, validated, immutable fields named `<section>_<key>`; build it with\n"
    "keywords, `from_toml(path)` or `from_dict(nested)`. Fields (TOML name, SI units):\n\n"
    + describe_fields())
