"""The `pbrtool` command group. Subcommands are imported when they are run (the command line's
one lazy import, by name through importlib), so that `pbrtool lint` starts without loading
NumPy, OpenImageIO or colour-science. pbrtool's own errors become exit codes here, once."""

from __future__ import annotations

import importlib

import click

from pbrtool import __version__
from pbrtool.cli.options import as_click_error
from pbrtool.errors import PbrtoolError

# command name -> module:function
COMMANDS = {
    "lint": "pbrtool.cli.lint:lint",
    "show": "pbrtool.cli.show:show",
    "bake-dfg": "pbrtool.cli.bake_dfg:bake_dfg",
    "prefilter": "pbrtool.cli.prefilter:prefilter",
    "preview": "pbrtool.cli.preview:preview",
    "env": "pbrtool.cli.env:env",
    "plan": "pbrtool.cli.scene:plan",
    "bake": "pbrtool.cli.scene:bake",
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        target = COMMANDS.get(name)
        if target is None:
            return None
        module, attribute = target.split(":")
        return getattr(importlib.import_module(module), attribute)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except PbrtoolError as error:
            raise as_click_error(error) from None


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pbrtool")
def main() -> None:
    """pbrtool: lint, bake and preview materials for Filament-style physically based rendering.

    \b
    Examples:
      pbrtool lint materials/
      pbrtool show materials/gold.json
      pbrtool bake-dfg -o dfg.exr
    """
