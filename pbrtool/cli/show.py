"""`pbrtool show`: the derived shading inputs a renderer gets from a material."""

from __future__ import annotations

import json

import click

from pbrtool.cli.options import json_option, quiet
from pbrtool.jobs.show import TARGETS
from pbrtool.jobs.show import show as show_job


def _text(value) -> str:
    if value is None:
        return "- (not used: a pure metal's f0 is its base colour)"
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.6g}" for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


@click.command("show")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, allow_dash=True))
@click.option("--target", type=click.Choice(TARGETS), default="desktop", show_default=True,
              help="Renderer whose roughness clamp applies.")
@click.option("--format", "output_format", type=click.Choice(["text", "json"]), default="text", hidden=True,
              help="The older spelling of --json (--format json).")
@json_option
@quiet("Print nothing: the exit status says whether the material loads.")
def show(path, target, output_format, as_json, quiet):
    """Print the linear shading inputs (diffuse color, f0, alpha, IOR, ...) of a material.

    Example: pbrtool show materials/gold.json
    """
    inputs = show_job(path, target)
    if quiet:  # the exit status says whether the material loads
        return
    if as_json or output_format == "json":
        click.echo(json.dumps(inputs, indent=2))
        return
    width = max(len(k) for k in inputs)
    for key, value in inputs.items():
        click.echo(f"{key:<{width}}  {_text(value)}")
