"""`pbrtool plan` and `pbrtool bake`: what a look-dev scene needs, and baking exactly that."""

from __future__ import annotations

import json
from pathlib import Path

import click

from pbrtool.cli.options import InputProblem


def _load(path: Path):
    from pbrtool.scene.bake import SceneError, load_scene

    try:
        return load_scene(path)
    except SceneError as problem:
        raise InputProblem(str(problem)) from None


@click.command("plan")
@click.argument("scene", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--format", "output_format", type=click.Choice(["text", "json"]), default="text", show_default=True)
def plan(scene, output_format):
    """Print what `pbrtool bake` will compute for a scene, why, and what it skips.

    Example: pbrtool plan lookdev/sky.json
    """
    loaded = _load(scene)
    result = loaded.plan()
    if output_format == "json":
        click.echo(json.dumps({
            "steps": [{"kind": s.kind, "output": s.output, "parameters": s.parameters, "reason": s.reason,
                       "expected_error": s.expected_error} for s in result.steps],
            "skipped": [{"what": w, "why": y} for w, y in result.skipped], "notes": result.notes}, indent=2))
        return
    click.echo(f"scene {scene} -> {loaded.output}/ ({len(loaded.materials)} materials: {', '.join(loaded.names)})")
    for step in result.steps:
        error = f", expected error {step.expected_error:.1e}" if step.expected_error is not None else ""
        click.echo(f"  compute {step.output}: {step.kind} {step.parameters}{error}")
        click.echo(f"          because {step.reason}")
    for what, why in result.skipped:
        click.echo(f"  skip    {what}: {why}")
    for note in result.notes:
        click.echo(f"  note    {note}")


@click.command("bake")
@click.argument("scenes", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--force", is_flag=True, help="Recompute every output even if its inputs did not change.")
@click.option("-q", "--quiet", is_flag=True)
def bake(scenes, force, quiet):
    """Bake what each scene needs (DFG, prefiltered levels, SH) and render its previews, into the
    scene's output folder with a manifest.json; unchanged inputs are not recomputed.

    Example: pbrtool bake lookdev/sky.json
    """
    from pbrtool.scene.bake import bake_scene

    log = (lambda message: None) if quiet else click.echo
    failed = []
    for path in scenes:
        try:
            loaded = _load(path)
            manifest = bake_scene(loaded, force=force, log=log)
        except InputProblem as problem:
            click.echo(f"error: {problem.message}", err=True)
            failed.append(path)
            continue
        if not quiet:
            click.echo(f"{path}: manifest {loaded.output / 'manifest.json'} ({len(manifest['outputs'])} outputs)")
    if failed:
        raise InputProblem(f"{len(failed)} of {len(scenes)} scenes failed: {', '.join(map(str, failed))}")
