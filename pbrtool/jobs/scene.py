"""Jobs: plan a look-dev scene, and bake it (or many) into its output folder with a manifest,
skipping outputs whose inputs have not changed."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pbrtool import __version__
from pbrtool.errors import OutputError, PbrtoolError
from pbrtool.io.files import folder_lock, output_errors
from pbrtool.io.images import use_threads
from pbrtool.io.manifest import read_manifest, write_manifest
from pbrtool.jobs.distributed import DEFAULT_TIMEOUT, bake_distributed
from pbrtool.jobs.progress import Progress
from pbrtool.jobs.scene_steps import BakeState, reload_step, run_step
from pbrtool.scene.cache import is_up_to_date, previous_outputs, step_inputs, step_keys, step_status
from pbrtool.scene.loading import LoadedScene, SceneError, load_scene, sha256
from pbrtool.scene.plan import Plan

__all__ = ["PlannedScene", "plan_scene", "bake_scene", "bake_one", "scene_files", "BatchResult", "bake_scenes",
           "SceneError"]


@dataclass
class PlannedScene:
    loaded: LoadedScene
    plan: Plan
    status: dict[str, tuple[str, str]] = field(default_factory=dict)  # output -> ("up to date" | "compute", why)


def _load(path: Path, accuracy: float | None, allow_outside: bool = False) -> LoadedScene:
    loaded = load_scene(Path(path), allow_outside)
    if accuracy is not None:
        loaded.scene = loaded.scene.model_copy(update={"accuracy": accuracy})
    return loaded


def plan_scene(path: Path, accuracy: float | None = None, allow_outside: bool = False) -> PlannedScene:
    """What a bake of the scene computes, why, and what it skips (`accuracy` overrides the scene's)."""
    loaded = _load(path, accuracy, allow_outside)
    plan = loaded.plan()
    return PlannedScene(loaded, plan, step_status(loaded, plan))


def bake_scene(loaded: LoadedScene, *, force: bool = False, log: Callable[[str], None] = lambda message: None,
               progress: Progress | None = None, jobs: int = 1) -> dict:
    """Run the plan into the output folder; return the manifest (also written as manifest.json)."""
    out = loaded.output
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{out}: cannot make the output folder: {error.strerror or error}"
                          + (" (a file has that name)" if out.exists() and not out.is_dir() else "")) from None
    with output_errors(), folder_lock(out):
        return _bake_locked(loaded, out, force=force, log=log, progress=progress, jobs=jobs)


def _bake_locked(loaded: LoadedScene, out: Path, *, force: bool, log: Callable[[str], None],
                 progress: Progress | None, jobs: int = 1) -> dict:
    previous = {} if force else previous_outputs(out)
    plan = loaded.plan()
    keys = step_keys(loaded, plan)
    inputs = step_inputs(loaded, plan)
    if all(is_up_to_date(step, out, previous, keys) for step in plan.steps):
        log("up to date: nothing to do")
        return read_manifest(out)
    state = BakeState(loaded, f"pbrtool bake {loaded.path.name}", progress=progress, jobs=jobs)
    entries = []
    for step in plan.steps:
        target = out / step.output
        if is_up_to_date(step, out, previous, keys):
            entries.append(previous[step.output])
            log(f"up to date: {step.output}")
            reload_step(step, target, state)
            continue
        start = time.perf_counter()
        error = run_step(step, target, state)
        seconds = time.perf_counter() - start
        entries.append({"file": step.output, "kind": step.kind, "parameters": step.parameters,
                        "reason": step.reason, "key": keys[step.output], "inputs": inputs[step.output],
                        "sha256": sha256(target.read_bytes()), "seconds": round(seconds, 3), "error": error})
        log(f"wrote {target} ({seconds:.2f} s)")
    for note in state.notes:
        log(note)
    manifest = {"pbrtool": __version__, "scene": loaded.path.name, "outputs": entries,
                "skipped": [{"what": w, "why": y} for w, y in plan.skipped], "notes": plan.notes}
    write_manifest(out, manifest)
    return manifest


def bake_one(path: str, force: bool = False, accuracy: float | None = None,
             log: Callable[[str], None] = lambda message: None, progress: Progress | None = None,
             allow_outside: bool = False, jobs: int = 1) -> dict:
    """One scene's bake from its file (a task for Dask workers too): the manifest, or SceneError.
    `jobs`: processes for each step (the same bytes whatever the count)."""
    return bake_scene(_load(Path(path), accuracy, allow_outside), force=force, log=log, progress=progress, jobs=jobs)


def bake_task(path: str, force: bool = False, accuracy: float | None = None, allow_outside: bool = False) -> dict:
    """bake_one as a Dask task: a scene that fails as users' scenes fail comes back as {"error": message}."""
    try:
        return bake_one(path, force, accuracy, allow_outside=allow_outside)
    except PbrtoolError as problem:
        return {"error": str(problem)}


def scene_files(paths: Sequence[Path]) -> list[Path]:
    """Scene files as given, folders expanded to their *.json files (sorted)."""
    found = []
    for path in map(Path, paths):
        found.extend(sorted(path.glob("*.json")) if path.is_dir() else [path])
    return found


@dataclass
class BatchResult:
    manifests: dict[Path, dict] = field(default_factory=dict)
    failures: dict[Path, str] = field(default_factory=dict)  # scene -> message


def bake_scenes(paths: Sequence[Path], *, force: bool = False, accuracy: float | None = None, workers: int = 1,
                scheduler: str | None = None, timeout: float = DEFAULT_TIMEOUT, allow_outside: bool = False,
                jobs: int = 1,
                log: Callable[[str], None] = lambda message: None,
                progress: Progress | None = None,
                on_done: Callable[[Path, dict | None, str | None], None] | None = None) -> BatchResult:
    """Bake every scene (folders: their *.json), serially or through Dask (`workers` > 1 local
    processes, or an existing cluster at `scheduler`). A failed scene is recorded and the others
    go on; `on_done(path, manifest, error)` is called as each finishes. `jobs`: processes for each
    step of a serial bake (Dask's workers bake one scene a process)."""
    files = scene_files(paths)
    result = BatchResult()

    def done(path: Path, manifest: dict | None, error: str | None) -> None:
        if error is None:
            result.manifests[path] = manifest
        else:
            result.failures[path] = error
        if on_done is not None:
            on_done(path, manifest, error)

    if workers == 1 and scheduler is None:
        use_threads(jobs)  # OpenImageIO's reading and writing
        for path in files:
            try:
                done(path, bake_one(str(path), force, accuracy, log, progress, allow_outside, jobs), None)
            except PbrtoolError as problem:
                done(path, None, str(problem))
    else:
        task = functools.partial(bake_task, allow_outside=allow_outside)
        bake_distributed(task, files, force, accuracy, workers, scheduler, progress, done, timeout)
    return result
