"""The solver layer: advancing a model's State in time.

`simulator` (launches, records, progress, interrupts, instabilities), `kernels` (the fused
position Verlet step, one system per thread or part), `lanes` (the same step, 8 systems as SIMD
lanes), `workspace` (their per-element Taichi fields), `layout` (the loop per architecture),
`partition` (one system across threads), `stability` (the stable time step), `batch_cost` (the
wall time of a batch, and the cheapest cuts of runs into batches), `energy`."""
