"""Inputs shared by rendering commands: environments (file or preset), prebaked IBL, sun color."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pbrtool.cli.options import InputProblem

PRESET_WIDTH = 1024
PREVIEW_IBL_FACE = 256


def load_environment(env: str, scale: float = 1.0) -> np.ndarray:
    """A lat-long radiance image [H, W, 3] float32 from a preset name or a file (cubes are
    resampled to lat-long 4S x 2S)."""
    from pbrtool.ibl import envmap, procedural
    from pbrtool.io.environments import EnvironmentFileError, read_environment

    if env in procedural.PRESETS and not Path(env).exists():
        image = procedural.PRESETS[env](PRESET_WIDTH)
    else:
        try:
            source = read_environment(Path(env))
        except EnvironmentFileError as problem:
            raise InputProblem(f"{problem} (or name a preset: {', '.join(procedural.PRESETS)})") from None
        image = source.image
        if source.layout == "cube":
            image = envmap.cube_to_latlong(envmap.image_to_cube(source.image))
    return (image * np.float32(scale)).astype(np.float32)


def needed_levels(materials, levels: int = 5) -> set[int]:
    """Prefiltered levels the Materials' specular, clear-coat and sheen lookups read."""
    from pbrtool.ibl.prefilter import levels_read
    from pbrtool.material.derived import environment_lobes

    return {k for m in materials for _, r in environment_lobes(m) for k in levels_read(r, levels)}


def prefilter_ibl(environment, face: int, materials=()):
    """IblLighting prefiltered now from an Environment (only the levels the materials read), for
    spheres of `face` pixels."""
    from pbrtool.ibl.irradiance import sh_irradiance
    from pbrtool.ibl.prefilter import PrefilterQuality, prefilter_levels
    from pbrtool.render.split_sum import IblLighting

    # a face of about half the sphere's pixel size keeps reflections sharp; the pyramid's base
    # is the face itself (pbrtool prefilter goes up to twice as fine, for its accuracy figures)
    size = int(np.clip(1 << max(face - 1, 1).bit_length() - 1, 16, PREVIEW_IBL_FACE))
    result = prefilter_levels(environment, size, 5, quality=PrefilterQuality(samples=48), source_face=size,
                              needed=needed_levels(materials) if materials else None)
    return IblLighting(result.levels, result.roughness, sh_irradiance(environment))


def read_ibl(path: Path, materials=(), scale: float = 1.0):
    """IblLighting from a `pbrtool prefilter` cube file, times `scale`: level 0 (the environment
    itself, for the background) and the levels the materials read (all with no materials; the
    others stay None, unread), and the SH irradiance the file carries in pbrtool:sh."""
    from pbrtool.ibl import envmap
    from pbrtool.ibl.environment import Environment
    from pbrtool.ibl.irradiance import sh_irradiance
    from pbrtool.io.environments import EnvironmentFileError, read_environment_levels
    from pbrtool.io.images import read_attributes
    from pbrtool.render.split_sum import IblLighting

    try:
        attributes = read_attributes(path)
    except OSError as problem:
        raise InputProblem(str(problem)) from None
    roughness = attributes.get("pbrtool:roughness")
    count = attributes.get("pbrtool:levels")
    if roughness is None or count is None:
        raise InputProblem(f"{path}: not written by pbrtool prefilter (no pbrtool:roughness); "
                           "make one with pbrtool prefilter ENV -o FILE")
    if attributes.get("pbrtool:layout", "cube") != "cube":
        raise InputProblem(f"{path}: has lat-long levels; the preview reads cube files: "
                           "pbrtool prefilter ENV --layout cube -o FILE")
    count = int(count)
    wanted = {0} | (needed_levels(materials, count) if materials else set(range(count)))
    try:
        files = read_environment_levels(path, wanted, count)
    except EnvironmentFileError as problem:
        raise InputProblem(str(problem)) from None
    levels = [None if f is None else envmap.image_to_cube(f * np.float32(scale)) for f in files]
    stored = attributes.get("pbrtool:sh")
    if stored is not None and np.size(stored) == 27:
        sh = np.asarray(stored, np.float64).reshape(9, 3) * scale
    else:  # a file from before pbrtool:sh: project level 0 (the environment at the file's resolution)
        sh = sh_irradiance(Environment("cube", levels[0]))
    return IblLighting(levels, np.asarray(roughness[:count]), sh)


def sun_color(kelvin: float) -> np.ndarray:
    """Linear Rec.709 color of a black body at `kelvin`, scaled to unit luminance (colour-science)."""
    from pbrtool.colour_science import colour

    c = colour()
    xy = c.temperature.CCT_to_xy(kelvin, method="Kang 2002" if kelvin <= 25000 else "CIE Illuminant D Series")
    xyz = c.xy_to_XYZ(xy)
    rgb = c.XYZ_to_RGB(xyz, c.RGB_COLOURSPACES["sRGB"], illuminant=xy, chromatic_adaptation_transform=None)
    rgb = np.maximum(np.asarray(rgb, np.float64), 0.0)
    return rgb / float(c.RGB_luminance(rgb, c.RGB_COLOURSPACES["sRGB"].primaries, c.RGB_COLOURSPACES["sRGB"].whitepoint))
