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
            size = source.image.shape[1]
            cube = envmap.image_to_cube(source.image)
            d = envmap.latlong_directions(4 * size, 2 * size).reshape(-1, 3)
            image = envmap.cube_lookup(cube, d).reshape(2 * size, 4 * size, 3).astype(np.float32)
    return (image * np.float32(scale)).astype(np.float32)


def needed_levels(materials, levels: int = 5) -> set[int]:
    """Prefiltered levels the materials' specular, clear-coat and sheen lookups read."""
    from pbrtool.ibl.prefilter import levels_read

    needed = set()
    for m in materials:
        if m.shading_model == "unlit":
            continue
        needed |= levels_read(m.perceptual_roughness, levels)
        if m.clear_coat > 0:
            needed |= levels_read(m.clear_coat_perceptual_roughness, levels)
        if m.shading_model == "lit" and max(m.sheen_color) > 0:
            needed |= levels_read(m.sheen_perceptual_roughness, levels)
    return needed


def load_ibl(path: Path | None, environment: np.ndarray, face: int, materials=()):
    """IblLighting from a `pbrtool prefilter` file, or prefiltered now from the environment
    (only the levels the materials read)."""
    from pbrtool.ibl import envmap
    from pbrtool.ibl.environment import Environment
    from pbrtool.ibl.irradiance import sh_irradiance
    from pbrtool.ibl.prefilter import PrefilterQuality, prefilter_levels
    from pbrtool.io.images import read_attributes
    from pbrtool.render.split_sum import IblLighting

    env = Environment("latlong", environment)
    sh = sh_irradiance(env)
    if path is None:
        # a face of about half the sphere's pixel size keeps reflections sharp; the pyramid's base
        # is the face itself (pbrtool prefilter goes up to twice as fine, for its accuracy figures)
        size = int(np.clip(1 << max(face - 1, 1).bit_length() - 1, 16, PREVIEW_IBL_FACE))
        result = prefilter_levels(env, size, 5, quality=PrefilterQuality(samples=48), source_face=size,
                                  needed=needed_levels(materials) if materials else None)
        return IblLighting(result.levels, result.roughness, sh)
    import OpenImageIO as oiio

    attributes = read_attributes(path)
    roughness = attributes.get("pbrtool:roughness")
    count = attributes.get("pbrtool:levels")
    if roughness is None or count is None or attributes.get("pbrtool:layout", "cube") != "cube":
        raise InputProblem(f"{path}: not a cube written by pbrtool prefilter (no pbrtool:roughness); "
                           "make one with pbrtool prefilter ENV -o FILE")
    image_input = oiio.ImageInput.open(str(path))
    levels = []
    try:
        for level in range(int(count)):
            if not image_input.seek_subimage(0, level):
                raise InputProblem(f"{path}: has fewer mip levels than its pbrtool:levels says")
            spec = image_input.spec()
            pixels = image_input.read_image(0, level, 0, 3, oiio.FLOAT)
            if pixels is None:
                raise InputProblem(f"{path}: cannot read mip level {level} ({image_input.geterror()})")
            pixels = np.asarray(pixels).reshape(spec.height, spec.width, 3)
            levels.append(envmap.image_to_cube(pixels))
    finally:
        image_input.close()
    return IblLighting(levels, np.asarray(roughness[: int(count)]), sh)


def sun_color(kelvin: float) -> np.ndarray:
    """Linear Rec.709 color of a black body at `kelvin`, scaled to unit luminance (colour-science)."""
    from pbrtool.colour_science import colour

    c = colour()
    xy = c.temperature.CCT_to_xy(kelvin, method="Kang 2002" if kelvin <= 25000 else "CIE Illuminant D Series")
    xyz = c.xy_to_XYZ(xy)
    rgb = c.XYZ_to_RGB(xyz, c.RGB_COLOURSPACES["sRGB"], illuminant=xy, chromatic_adaptation_transform=None)
    rgb = np.maximum(np.asarray(rgb, np.float64), 0.0)
    return rgb / float(c.RGB_luminance(rgb, c.RGB_COLOURSPACES["sRGB"].primaries, c.RGB_COLOURSPACES["sRGB"].whitepoint))
