"""The model layer: what a run simulates, before and apart from how it is advanced.

`rod` (one rod's reference configuration and per-element material), `system` (a System of rods,
ends, forces, drag, joints, muscles and contact, frozen by `Model.stack` into a Model of constant
arrays), `state` (the State a Model makes: what changes every step), `waveforms` (prescribed
motions and forces in time), `geometry` (Eqs. S3, S4, S8, S9, S10 and Re_f) and `builders`.
No module here imports Taichi."""
