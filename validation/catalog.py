"""The validation cases by name, in the order they run and are reported, and their modules.
Kept free of heavy imports: the command line's help and the report read it."""
from __future__ import annotations

CASES: dict[str, str] = {
    "frequency-response": "taichi_rods_validation.frequency_response",
    "table-s3": "taichi_rods_validation.table_s3",
    "muscle-leg-deflection": "taichi_rods_validation.muscle_leg_deflection",
    "sperm-collapse": "taichi_rods_validation.sperm_collapse",
    "tail-count": "taichi_rods_validation.tail_count",
    "actuation-amplitude": "taichi_rods_validation.actuation_amplitude",
    "single-tail-trajectory": "taichi_rods_validation.single_tail_trajectory",
    "convergence": "taichi_rods_validation.convergence",
    "muscular-flagella": "taichi_rods_validation.muscular_flagella",
}
