"""The light a render uses: environments from files or presets, the split-sum lighting
prefiltered for a preview, or read from a prefiltered file (`--ibl`)."""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from pbrtool.errors import InputError, UsageError
from pbrtool.ibl import envmap, gpu_cube, procedural
from pbrtool.ibl.environment import Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.ibl.levels import DEFAULT_LEVELS, levels_read
from pbrtool.ibl.presets import PRESET_NAMES, PRESET_WIDTH
from pbrtool.io.environments import EnvironmentFileError, read_environment
from pbrtool.io.prefiltered import read_prefiltered, read_prefiltered_header
from pbrtool.material.derived import environment_lobes
from pbrtool.material.schema import Material
from pbrtool.render.split_sum import IblLighting
from pbrtool.shading.sh import from_shader

__all__ = ["is_preset", "load_environment", "needed_levels", "prefilter_for_preview", "read_ibl",
           "PREVIEW_IBL_FACE"]

PREVIEW_IBL_FACE = 256  # largest face a preview prefilters


def is_preset(env: str | Path) -> bool:
    """Whether `env` names a built-in preset (a file of that name wins)."""
    return str(env) in PRESET_NAMES and not Path(env).exists()


def load_environment(env: str | Path, scale: float = 1.0, notes: list[str] | None = None) -> np.ndarray:
    """A lat-long radiance image [H, W, 3] float32 from a preset name or a file (cubes are
    resampled to lat-long 4S x 2S), times `scale`; what the reader says of the file (a lossy
    map's ringing kept signed) is appended to `notes`."""
    if is_preset(env):
        image = procedural.PRESETS[str(env)](PRESET_WIDTH)
    elif not Path(env).exists():
        close = difflib.get_close_matches(str(env), PRESET_NAMES, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"the presets are {', '.join(PRESET_NAMES)}"
        raise UsageError(f"{env!r} is neither a file nor a preset; {hint}", option="--env")
    else:
        try:
            source = read_environment(Path(env))
        except EnvironmentFileError as problem:
            raise InputError(f"{problem} (or name a preset: {', '.join(PRESET_NAMES)})") from None
        image = source.image
        note = source.note(env)
        if notes is not None and note:
            notes.append(note)
        if source.layout == "cube":
            image = envmap.cube_to_latlong(envmap.image_to_cube(source.image))
    return (image * np.float32(scale)).astype(np.float32)


def needed_levels(materials: Iterable[Material], levels: int = DEFAULT_LEVELS) -> set[int]:
    """Prefiltered levels the materials' specular, clear-coat and sheen lookups read."""
    return {k for m in materials for _, r in environment_lobes(m) for k in levels_read(r, levels)}


def prefilter_for_preview(environment: Environment, cell: int, materials: list[Material] = ()) -> IblLighting:
    """Split-sum lighting prefiltered now (only the levels the materials read), for spheres of
    `cell` pixels: a face of about half the sphere's size keeps reflections sharp; the finest
    clusters are twice as fine as the face (pbrtool prefilter goes down to the source's texels)."""
    from pbrtool.ibl.prefilter import PrefilterQuality, prefilter_levels  # noqa: PLC0415 - not for reference renders

    size = int(np.clip(1 << max(cell - 1, 1).bit_length() - 1, 16, PREVIEW_IBL_FACE))
    result = prefilter_levels(environment, size, DEFAULT_LEVELS, quality=PrefilterQuality("draft", finest=2 * size),
                              needed=needed_levels(materials) if materials else None)
    # the levels as an engine file stores them: clamped at 0 (a signed source's ringing)
    levels = [None if level is None else np.maximum(level, 0.0) for level in result.levels]
    return IblLighting(levels, result.roughness, sh_irradiance(environment))


def _engine_levels(faces: list[np.ndarray], wanted: set[int], scale: float) -> list:
    """The GPU faces (texel centers) that are read, RGB, times `scale`; None for the others."""
    return [(level[..., :3] * np.float32(scale)).astype(np.float32) if k in wanted else None
            for k, level in enumerate(faces)]


def _read_engine_ibl(path: Path, materials: list[Material], scale: float) -> IblLighting:
    """Split-sum lighting from a Filament IBL folder (or its _ibl.ktx) or a KTX2 cube map, read as
    the engine reads it: faces in the GPU's frame, whether or not they were written mirrored (a
    --no-mirror folder shows its map flipped in x, in the engine and here), the SH as stored."""
    from pbrtool.ibl.prefilter import level_roughness  # noqa: PLC0415 - lazy, as the readers
    from pbrtool.io.filament_ibl import read_filament_ibl  # noqa: PLC0415 - only for engine files
    from pbrtool.io.ktx import read_ktx2  # noqa: PLC0415

    if path.suffix.lower() == ".ktx2":
        faces, prescaled = read_ktx2(path).levels, None
    else:
        folder = read_filament_ibl(path)
        faces, prescaled = folder.levels, folder.sh
    count = len(faces)
    wanted = {0} | (needed_levels(materials, count) if materials else set(range(count)))
    levels = _engine_levels(faces, wanted, scale)
    # the environment itself as an internal cube, for the background and the reference half of --compare
    w = levels[0].shape[1]
    background = gpu_cube.lookup(levels[0], envmap.unit_cube_directions(w)).reshape(6, w, w, 3)
    if prescaled is not None:
        sh = from_shader(prescaled) * scale
    else:
        sh = sh_irradiance(Environment("cube", background))
    # the specular levels are read as the engine reads them: bilinear at texel centers, no resampling
    return IblLighting(levels, level_roughness(count), sh, gpu_cube.lookup, background.astype(np.float32))


def read_ibl(path: Path, materials: list[Material] = (), scale: float = 1.0) -> IblLighting:
    """Split-sum lighting from a prefiltered file, times `scale`: level 0 (the environment
    itself, for the background) and the levels the materials read (all with no materials; the
    others stay None, unread), and the SH irradiance the file carries (pbrtool:sh, or the KTX
    "sh" key). Reads pbrtool's OpenEXR files, Filament IBL folders (cmgen's or pbrtool's) and
    KTX2 cube maps."""
    path = Path(path)
    if path.is_dir() or path.suffix.lower() in (".ktx", ".ktx2"):
        return _read_engine_ibl(path, materials, scale)
    header = read_prefiltered_header(path)
    wanted = {0} | (needed_levels(materials, header.levels) if materials else set(range(header.levels)))
    try:
        stored = read_prefiltered(path, wanted, header)
    except EnvironmentFileError as problem:
        raise InputError(str(problem)) from None
    levels = [None if level is None else level * np.float32(scale) for level in stored.levels]
    if header.sh is not None:
        sh = header.sh * scale
    else:  # a file from before pbrtool:sh: project level 0 (the environment at the file's resolution)
        sh = sh_irradiance(Environment("cube", levels[0]))
    return IblLighting(levels, np.asarray(header.roughness), sh)
