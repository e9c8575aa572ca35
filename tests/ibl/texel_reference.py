"""An independent reference for prefiltering real maps, written from the equations and importing
no pbrtool code: the texels' directions and solid angles follow OpenEXR's envmap formulas
(ImfEnvmap.cpp), and the GGX lobe is Walter et al. 2007 eq. 33,
D(h) = alpha^2 / (pi cos^4(theta_h) (alpha^2 + tan^2(theta_h))^2), times <d.l>, with
cos^2(theta_h) = (1 + d.l) / 2 (n = v = d). Float64, summed over every texel in chunks.
"""

from pathlib import Path

import numpy as np
import OpenImageIO as oiio


def read_pixels(path: Path) -> np.ndarray:
    """Level 0 of the file as float RGB, read with OpenImageIO directly."""
    image = oiio.ImageInput.open(str(path))
    spec = image.spec()
    pixels = image.read_image(0, 0, 0, 3, oiio.FLOAT).reshape(spec.height, spec.width, 3)
    image.close()
    return pixels.astype(np.float64)


def latlong_texels(image):
    """OpenEXR LatLongMap: pixel (x, y) at latitude pi (1/2 - y/(H-1)), longitude 2 pi (1/2 - x/(W-1));
    its cell spans half a pixel either way (half cells on the edges)."""
    height, width = image.shape[:2]
    latitude = np.pi * (0.5 - np.arange(height) / (height - 1))
    longitude = 2 * np.pi * (0.5 - np.arange(width) / (width - 1))
    lat, lon = np.meshgrid(latitude, longitude, indexing="ij")
    d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], -1)
    half = 0.5 * np.pi / (height - 1)
    band = np.sin(np.minimum(latitude + half, np.pi / 2)) - np.sin(np.maximum(latitude - half, -np.pi / 2))
    column = np.full(width, 2 * np.pi / (width - 1))
    column[[0, -1]] /= 2
    return d.reshape(-1, 3), (band[:, None] * column[None, :]).ravel(), image.reshape(-1, 3)


def cube_texels(image):
    """OpenEXR CubeMap, a 1:6 strip: position (i, j) of face f at a = 2i/(S-1) - 1, b = 2j/(S-1) - 1,
    direction +X (1, a, b), -X (-1, a, b), +Y (a, 1, b), -Y (a, -1, b), +Z (a, b, 1), -Z (a, b, -1),
    stored at the strip's (column, row) of ImfEnvmap's pixelPosition; a cell spans half a texel
    either way, and the solid angle of [x0, x1] x [y0, y1] on a face is the sum over its corners
    of +-atan(x y / sqrt(x^2 + y^2 + 1))."""
    size = image.shape[1]
    last = size - 1
    grid = np.linspace(-1, 1, size)
    j, i = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    a, b = grid[i], grid[j]
    lo, hi = np.maximum(grid - 1 / last, -1), np.minimum(grid + 1 / last, 1)

    def corner(x, y):
        return np.arctan(x * y / np.sqrt(x * x + y * y + 1))

    omega = corner(hi[i], hi[j]) - corner(lo[i], hi[j]) - corner(hi[i], lo[j]) + corner(lo[i], lo[j])
    one = np.ones_like(a)
    axes = [(one, a, b), (-one, a, b), (a, one, b), (a, -one, b), (a, b, one), (a, b, -one)]
    place = [(j, last - i), (last - j, last - i), (i, last - j), (i, j), (last - i, last - j), (i, last - j)]
    directions, omegas, radiance = [], [], []
    for face in range(6):
        d = np.stack(axes[face], -1).reshape(-1, 3)
        directions.append(d / np.linalg.norm(d, axis=1, keepdims=True))
        omegas.append(omega.ravel())
        column, row = place[face]
        radiance.append(image[face * size + row.ravel(), column.ravel()])
    return np.concatenate(directions), np.concatenate(omegas), np.concatenate(radiance)


def ggx_lobe(cos_gamma, alpha):
    cos2 = np.clip(0.5 * (1 + cos_gamma), 1e-12, 1)
    tan2 = (1 - cos2) / cos2
    d = alpha**2 / (np.pi * cos2**2 * (alpha**2 + tan2) ** 2)
    return d * np.maximum(cos_gamma, 0)


def reference(directions, texels, alpha, chunk=1 << 15):
    """sum_j L_j w_j K(d . l_j) / sum_j w_j K(d . l_j) over every texel j (signed radiance as it is)."""
    texel_directions, omega, radiance = texels
    numerator, denominator = np.zeros((len(directions), 3)), np.zeros((len(directions), 1))
    for start in range(0, len(omega), chunk):
        part = slice(start, start + chunk)
        weights = ggx_lobe(directions @ texel_directions[part].T, alpha) * omega[part][None, :]
        numerator += weights @ radiance[part]
        denominator += weights.sum(axis=1, keepdims=True)
    return numerator / denominator


def irradiance(directions, texels, chunk=1 << 15):
    """E(n)/pi = (1/pi) sum_j L_j w_j <n . l_j>."""
    texel_directions, omega, radiance = texels
    total = np.zeros((len(directions), 3))
    for start in range(0, len(omega), chunk):
        part = slice(start, start + chunk)
        total += (np.maximum(directions @ texel_directions[part].T, 0.0) * omega[part][None, :]) @ radiance[part]
    return total / np.pi


def texels_of(path):
    """(directions, solid angles, radiance) of every texel of a lat-long or cube-strip file."""
    image = read_pixels(path)
    return cube_texels(image) if image.shape[0] == 6 * image.shape[1] else latlong_texels(image)


def level_roughness(levels):
    """Perceptual roughness of level k of `levels`: r_k = 1 - sqrt(1 - k / (levels - 1)), the
    inverse of Filament's lod = (levels - 1) r (2 - r)."""
    return 1.0 - np.sqrt(1.0 - np.arange(levels) / (levels - 1))


def relative_error(value, expected):
    """|value - expected| (max over RGB) over the largest |expected| channel, per direction."""
    return np.abs(value - expected).max(axis=1) / np.abs(expected).max(axis=1)
