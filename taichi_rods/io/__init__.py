"""The io layer: `atomic` (write, fsync, rename), `strict_json` (NaN and inf as null) and
`provenance` (what ran, where, on which code)."""
