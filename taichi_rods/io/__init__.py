"""The io layer, the lowest: `atomic` (write, fsync, rename; files staged and published together),
`strict_json` (NaN and inf as null), `folder_lock` (one command per output folder) and
`out_folder` (an output folder that can be written, and that holds none of the command's inputs)."""
