"""`pbrtool show`: the derived shading inputs a renderer gets from a material."""

from __future__ import annotations

import json

import click

from pbrtool.cli.options import InputProblem


@click.command("show")
@click.argument("path", type=click.Path(exists=True, dir_okay=False, allow_dash=True))
@click.option("--target", type=click.Choice(["desktop", "mobile"]), default="desktop", show_default=True,
              help="Renderer whose roughness clamp applies.")
@click.option("--format", "output_format", type=click.Choice(["text", "json"]), default="text",
              show_default=True)
def show(path, target, output_format):
    """Print the linear shading inputs (diffuse color, f0, alpha, IOR, ...) of a material.

    Example: pbrtool show materials/gold.json
    """
    from pbrtool.io.files import read_input
    from pbrtool.material.derived import ROUGHNESS_CLAMP, shading_inputs
    from pbrtool.material.loading import MaterialError, load_material

    try:
        loaded = load_material(read_input(path))
    except MaterialError as error:
        lines = [f"{path}:{i.line}:{i.column}: {i.message} (fix: {i.fix})" for i in error.issues]
        raise InputProblem("cannot load the material:\n" + "\n".join(lines)) from None
    inputs = shading_inputs(loaded.material, ROUGHNESS_CLAMP[target]).to_dict()
    if output_format == "json":
        click.echo(json.dumps(inputs, indent=2))
        return
    width = max(len(k) for k in inputs)
    for key, value in inputs.items():
        if isinstance(value, tuple):
            value = "(" + ", ".join(f"{v:.6g}" for v in value) + ")"
        elif isinstance(value, float):
            value = f"{value:.6g}"
        click.echo(f"{key:<{width}}  {value}")
