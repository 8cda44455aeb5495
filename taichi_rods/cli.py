"""The `taichi-rods` command. The solver's own commands (simulate, sweep, fit, drift-correct) are added
here; validate, report and bench are plugins that the installed packages taichi_rods_validation,
taichi_rods_reports and taichi_rods_benchmarks register under the entry point group
`taichi_rods.commands`, so that the solver never imports them."""
from __future__ import annotations

import os
from importlib.metadata import entry_points

import click

# Taichi prints a banner to stdout when imported; stdout is for results and messages
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")

PLUGIN_GROUP = "taichi_rods.commands"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Batched Cosserat rod simulation for biohybrid swimmers, validated against the PNAS 2019 model."""


def _add_commands() -> None:
    from .swimmer.fit_command import fit
    from .swimmer.output import simulate_command
    from .swimmer.sweep_command import sweep
    from .tracking.drift_correction import drift_correct_command

    for command in (simulate_command, sweep, fit, drift_correct_command):
        main.add_command(command)
    for plugin in entry_points(group=PLUGIN_GROUP):
        main.add_command(plugin.load(), plugin.name)


_add_commands()

if __name__ == "__main__":
    main()
