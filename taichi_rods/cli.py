"""The `taichi-rods` command. The solver's own commands (simulate, sweep, fit, drift-correct) are added
here; validate, report and bench are plugins that the installed packages taichi_rods_validation,
taichi_rods_reports and taichi_rods_benchmarks register under the entry point group
`taichi_rods.commands`, so that the solver never imports them."""
from __future__ import annotations

import os
import sys
from importlib.metadata import entry_points
from pathlib import Path

import click

# Taichi prints a banner to stdout when imported; stdout is for results and messages
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "false")

PLUGIN_GROUP = "taichi_rods.commands"


class _Commands(click.Group):
    """The commands, each of which keeps its work on Ctrl-C or SIGTERM where it can; one that
    does not catch the interrupt itself (report, drift-correct) ends in one line, its staged
    files discarded, with exit 130 or 143 (interrupts.py), never a traceback or click's
    "Aborted!" and exit 1."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            from .runtime.interrupts import exit_code, stopped_by

            click.echo(f"{stopped_by()}: stopped before its files were complete; none of them was replaced",
                       err=True)
            sys.exit(exit_code())


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
def main() -> None:
    """Batched Cosserat rod simulation for biohybrid swimmers, validated against the PNAS 2019 model."""
    from .runtime.interrupts import terminate_as_interrupt

    terminate_as_interrupt()  # SIGTERM keeps what was computed, as Ctrl-C does (exit 143)
    _matplotlib_config_folder()


def _matplotlib_config_folder() -> None:
    """Where matplotlib's config folder cannot be written (HOME=/dev/null), point MPLCONFIGDIR at
    a folder of this user's in the temporary folder, before matplotlib is imported: matplotlib
    would otherwise print two lines of warnings in every run."""
    if os.environ.get("MPLCONFIGDIR"):
        return
    from .io.atomic import check_writable_folder, private_temp_folder

    config = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config") / "matplotlib"
    try:
        check_writable_folder(config)
    except OSError:
        folder = private_temp_folder("taichi-rods-mplconfig")
        if folder is not None:
            os.environ["MPLCONFIGDIR"] = str(folder)


def _add_commands() -> None:
    """The commands; a bad environment (TAICHI_RODS_BACKEND naming no installed backend) is one
    line and exit 2, whatever the command, --help included."""
    from .errors import InputError

    try:
        from .swimmer.fit_command import fit
        from .swimmer.output import simulate_command
        from .swimmer.sweep_command import sweep
        from .tracking.drift_correction import drift_correct_command

        commands = [(c, None) for c in (simulate_command, sweep, fit, drift_correct_command)]
        commands += [(plugin.load(), plugin.name) for plugin in entry_points(group=PLUGIN_GROUP)]
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    for command, name in commands:
        main.add_command(command, name)


_add_commands()

if __name__ == "__main__":
    main()
