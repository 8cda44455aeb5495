"""The validation cases by name, in the order they run and are reported, and their modules.
Kept free of heavy imports: the command line's help and the report read it."""
from __future__ import annotations

CASES: dict[str, str] = {
    "frequency-response": "validation.frequency_response",
    "table-s3": "validation.table_s3",
    "muscle-leg-deflection": "validation.muscle_leg_deflection",
    "sperm-collapse": "validation.sperm_collapse",
    "tail-count": "validation.tail_count",
    "actuation-amplitude": "validation.actuation_amplitude",
    "single-tail-trajectory": "validation.single_tail_trajectory",
}
