"""`pbrtool plan` and `pbrtool bake`: what a look-dev scene needs, and baking exactly that."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click

from pbrtool.cli.options import CommandError, echo_json, finite, json_option, quiet, quiet_option
from pbrtool.cli.progress import progress_factory, say
from pbrtool.jobs.process import usable_cores
from pbrtool.jobs.scene import PlannedScene, bake_scenes, plan_scene

ACCURACY = finite(0, 1, min_open=True, max_open=True)


def _plan_json(planned: PlannedScene) -> str:
    plan = planned.plan
    return json.dumps({
        "steps": [{"kind": s.kind, "output": s.output, "parameters": s.parameters, "reason": s.reason,
                   "expected_error": s.expected_error, "status": planned.status[s.output][0],
                   "why": planned.status[s.output][1]} for s in plan.steps],
        "skipped": [{"what": w, "why": y} for w, y in plan.skipped], "notes": plan.notes}, indent=2)


def _plan_text(scene: Path, planned: PlannedScene) -> list[str]:
    loaded, plan = planned.loaded, planned.plan
    lines = [f"scene {scene} -> {loaded.output}/ ({len(loaded.materials)} materials: {', '.join(loaded.names)})"]
    for step in plan.steps:
        error = f", expected error {step.expected_error:.1e}" if step.expected_error is not None else ""
        state, why = planned.status[step.output]
        label = "up to date" if state == "up to date" else f"compute (why: {why})"
        lines.append(f"  {step.output}: {label}: {step.kind} {json.dumps(step.parameters)}{error}")
        lines.append(f"          needed for {step.reason}")
    lines += [f"  skip    {what}: {why}" for what, why in plan.skipped]
    lines += [f"  note    {note}" for note in plan.notes]
    return lines


@click.command("plan")
@click.argument("scene", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--format", "output_format", type=click.Choice(["text", "json"]), default="text", hidden=True,
              help="The older spelling of --json (--format json).")
@click.option("--accuracy", type=ACCURACY, default=None,
              help="Error target (overrides the scene's): sample counts come from the measured error curves.")
@click.option("--allow-outside", is_flag=True,
              help="Let the output folder lie outside the scene's folder (never a root, home or a folder above it).")
@json_option
@quiet("Print nothing: the exit status says whether the scene can be baked.")
def plan(scene, output_format, accuracy, allow_outside, as_json, quiet):
    """Print what `pbrtool bake` will compute for a scene, why, and what it skips.

    Example: pbrtool plan lookdev/sky.json
    """
    planned = plan_scene(scene, accuracy, allow_outside)
    if quiet:  # the exit status says whether the scene can be baked
        return
    if as_json or output_format == "json":
        click.echo(_plan_json(planned))
        return
    for line in _plan_text(scene, planned):
        click.echo(line)


@click.command("bake")
@click.argument("scenes", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@click.option("--force", is_flag=True, help="Recompute every output even if its inputs did not change.")
@click.option("--workers", type=click.IntRange(1, 256), default=1, show_default=True,
              help="Bake scenes in parallel in this many local Dask worker processes (needs pbrtool[dask]).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Use an existing Dask cluster (e.g. tcp://10.0.0.5:8786) instead of local workers.")
@click.option("--timeout", type=finite(0.1, 3600), default=5.0, show_default=True, metavar="SECONDS",
              help="How long to wait for --scheduler to answer.")
@click.option("--accuracy", type=ACCURACY, default=None,
              help="Error target for every scene (overrides the scenes' own).")
@click.option("--allow-outside", is_flag=True,
              help="Let output folders lie outside their scene's folder (never a root, home or a folder above it).")
@click.option("--jobs", type=click.IntRange(1, 256), default=None, metavar="N",
              help="Processes for each step of a scene (DFG, prefilter) [default: every usable core; 1 a scene with "
                   "--workers or --scheduler]; the same bytes whatever N.")
@quiet_option
@json_option
def bake(scenes, force, workers, scheduler, timeout, accuracy, allow_outside, jobs, quiet, as_json):
    """Bake what each scene needs (DFG, prefiltered levels, SH) and render its previews, into the
    scene's output folder with a manifest.json; unchanged inputs are not recomputed. Folders bake
    every *.json scene in them; with --workers or --scheduler the scenes bake in parallel through
    Dask, with the same bytes as a serial run.

    \b
    Examples:
      pbrtool bake lookdev/sky.json
      pbrtool bake lookdev/ --workers 2
    """

    silent = quiet or as_json

    failed: list[str] = []  # each failed scene's error, one line, said once the batch is done

    def done(path, manifest, error):
        if error is not None:
            text = str(error)
            failed.append(text if text.startswith(f"{path}:") else f"{path}: {text}")
        else:
            say(f"{path}: {len(manifest['outputs'])} outputs, manifest in its output folder", silent)

    start = time.perf_counter()
    if jobs is None:
        jobs = 1 if workers > 1 or scheduler is not None else usable_cores()
    result = bake_scenes(scenes, force=force, accuracy=accuracy, workers=workers, scheduler=scheduler, timeout=timeout,
                         allow_outside=allow_outside, jobs=jobs,
                         log=lambda message: say(message, silent), progress=progress_factory(silent),
                         on_done=done)
    if as_json:
        echo_json({"command": "bake", "seconds": round(time.perf_counter() - start, 3),
                   "scenes": [{"scene": str(path), "outputs": manifest["outputs"]}
                              for path, manifest in result.manifests.items()],
                   "failed": [{"scene": str(path), "error": error} for path, error in result.failures.items()]})
    if result.failures:
        total = len(result.failures) + len(result.manifests)
        if total == 1:  # one scene: its error is the command's, in one line
            raise CommandError(failed[0] if failed else str(next(iter(result.failures.values()))))
        for text in failed:
            say(f"Error: {text}", err=True)
        raise CommandError(f"{len(result.failures)} of {total} scenes failed: {', '.join(map(str, result.failures))}")
