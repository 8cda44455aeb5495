"""The paper's numbers (`values`, reading `paper_values.toml`): the one place the design defaults,
the validation cases and the benchmarks take them from."""
