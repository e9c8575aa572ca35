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
@click.option("--accuracy", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=None,
              help="Error target (overrides the scene's): sample counts come from the measured error curves.")
def plan(scene, output_format, accuracy):
    """Print what `pbrtool bake` will compute for a scene, why, and what it skips.

    Example: pbrtool plan lookdev/sky.json
    """
    loaded = _load(scene)
    if accuracy is not None:
        loaded.scene = loaded.scene.model_copy(update={"accuracy": accuracy})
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


def _bake_one(path: str, force: bool, accuracy: float | None = None, log=lambda message: None) -> dict:
    """One scene's bake (a task for Dask workers too): the manifest, or SceneError."""
    from pbrtool.scene.bake import bake_scene, load_scene

    loaded = load_scene(Path(path))
    if accuracy is not None:
        loaded.scene = loaded.scene.model_copy(update={"accuracy": accuracy})
    return bake_scene(loaded, force=force, log=log)


def _scenes(paths) -> list[Path]:
    found = []
    for path in paths:
        found.extend(sorted(p for p in path.glob("*.json")) if path.is_dir() else [path])
    return found


@click.command("bake")
@click.argument("scenes", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@click.option("--force", is_flag=True, help="Recompute every output even if its inputs did not change.")
@click.option("--workers", type=click.IntRange(1, 256), default=1, show_default=True,
              help="Bake scenes in parallel in this many local Dask worker processes (needs pbrtool[dask]).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Use an existing Dask cluster (e.g. tcp://10.0.0.5:8786) instead of local workers.")
@click.option("--accuracy", type=click.FloatRange(0, 1, min_open=True, max_open=True), default=None,
              help="Error target for every scene (overrides the scenes' own).")
@click.option("-q", "--quiet", is_flag=True)
def bake(scenes, force, workers, scheduler, accuracy, quiet):
    """Bake what each scene needs (DFG, prefiltered levels, SH) and render its previews, into the
    scene's output folder with a manifest.json; unchanged inputs are not recomputed. Folders bake
    every *.json scene in them; with --workers or --scheduler the scenes bake in parallel through
    Dask, with the same bytes as a serial run.

    \b
    Examples:
      pbrtool bake lookdev/sky.json
      pbrtool bake lookdev/ --workers 2
    """
    from pbrtool.scene.bake import SceneError

    log = (lambda message: None) if quiet else click.echo
    paths = _scenes(scenes)
    failed = []
    if workers == 1 and scheduler is None:
        for path in paths:
            try:
                manifest = _bake_one(str(path), force, accuracy, log)
            except (SceneError, click.ClickException) as problem:
                message = problem.message if isinstance(problem, click.ClickException) else str(problem)
                click.echo(f"error: {path}: {message}", err=True)
                failed.append(path)
                continue
            if not quiet:
                click.echo(f"{path}: {len(manifest['outputs'])} outputs, manifest in its output folder")
    else:
        failed = _bake_distributed(paths, force, accuracy, workers, scheduler, quiet)
    if failed:
        raise InputProblem(f"{len(failed)} of {len(paths)} scenes failed: {', '.join(map(str, failed))}")


def _bake_distributed(paths, force, accuracy, workers, scheduler, quiet) -> list[Path]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise click.UsageError("--workers and --scheduler need Dask: pip install 'pbrtool[dask]'") from None
    from pbrtool.cli.progress import progress_bar

    import dask

    cluster = None
    try:
        if scheduler is None:
            # Dask's workers set MALLOC_TRIM_THRESHOLD_, which also stops glibc adapting its mmap
            # threshold: every large NumPy temporary is then mmapped and page-faulted afresh (measured:
            # 4x the system time and no speed-up on 2 cores). Keep glibc's defaults, one BLAS thread.
            dask.config.set({"distributed.nanny.pre-spawn-environ": {
                "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}})
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="20s")
    except OSError as problem:
        raise InputProblem(f"cannot reach the Dask scheduler {scheduler}: {problem}") from None
    failed = []
    try:
        futures = {client.submit(_bake_one, str(path), force, accuracy, pure=False): path for path in paths}
        with progress_bar(len(futures), "scenes", quiet) as advance:
            for future in as_completed(futures):
                path = futures[future]
                try:
                    manifest = future.result()
                    if not quiet:
                        click.echo(f"{path}: {len(manifest['outputs'])} outputs, manifest in its output folder")
                except Exception as problem:  # a task's failure is reported; the others go on
                    click.echo(f"error: {path}: {problem}", err=True)
                    failed.append(path)
                advance(1)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return failed
