"""The paper's swimmer as an application of the solver: a design file (`design`), the full and
reduced models built from it (`build`), batches run and measured (`run`, `metrics`), the files a
run writes and `taichi-rods simulate` (`output`), and grids of designs (`sweep`)."""
