"""Diffuse irradiance of an environment: 9-coefficient SH (Ramamoorthi and Hanrahan 2001) and a
small cube map by direct summation. Both store E(n)/pi, the radiance a white Lambertian surface
reflects, so that diffuse = diffuseColor * value (DESIGN.md "Spherical harmonics"). Float64 sums.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.ibl.environment import Environment, LightList, cube_texels, resample_to_cube, split_bright
from pbrtool.ibl.gpu_cube import face_directions
from pbrtool.shading import sh

__all__ = ["sh_irradiance", "irradiance_cube", "irradiance_faces", "irradiance_in", "irradiance_at"]


def sh_irradiance(environment: Environment) -> NDArray:
    """[9, 3] coefficients c_i with E(n)/pi = sum c_i Y_i(n), projected from every source texel."""
    if environment.layout == "latlong":
        return sh.irradiance_coefficients(sh.project_moments(_latlong_moments(environment)))
    total = np.zeros((9, 3))
    for directions, omega, radiance in environment.texels():
        total += sh.project(directions, omega, radiance)
    return sh.irradiance_coefficients(total)


def _latlong_moments(environment: Environment, chunk_rows: int = 256) -> NDArray:
    """sum over every texel of L m(w) dw for the monomials m of sh.MONOMIALS [10, C], by rows.

    The same sum as texel by texel, factored: a lat-long texel's direction is (cos(lat) sin(lon),
    sin(lat), cos(lat) cos(lon)) and its solid angle band(row) column(col), so each monomial is
    a function of the row times one of 1, sin, cos, sin^2, cos^2, sin cos of the longitude; one
    matrix product per chunk of rows gives those column sums (8K maps in well under a second)."""
    height, width, channels = environment.image.shape
    latitude, longitude = envmap.latlong_angles(width, height)
    longitude = longitude + np.radians(environment.rotation)  # rotate_y turns longitude by +angle
    omega = envmap.latlong_solid_angles(width, height)
    band, column = omega[:, 0], omega[0] / omega[0, 0]  # omega is their outer product
    sin, cos = np.sin(longitude), np.cos(longitude)
    by_longitude = np.stack([np.ones_like(sin), sin, cos, sin * sin, cos * cos, sin * cos], axis=1) * column[:, None]
    sl, cl = np.sin(latitude), np.cos(latitude)
    moments = np.zeros((10, channels))
    for start in range(0, height, chunk_rows):
        rows = slice(start, min(start + chunk_rows, height))
        # [rows, 6, C]: per row, the radiance summed against each longitude function
        g = np.tensordot(environment.image[rows].astype(np.float64), by_longitude, axes=([1], [0]))
        g = g.transpose(0, 2, 1)
        w = band[rows, None]
        s, c = sl[rows, None], cl[rows, None]
        one, g_sin, g_cos, g_sin2, g_cos2, g_sincos = (g[:, k] for k in range(6))
        terms = (one, c * g_sin, s * one, c * g_cos, c * s * g_sin, s * c * g_cos, c * c * g_cos2,
                 c * c * g_sincos, c * c * g_sin2, s * s * one)
        moments += np.stack([np.sum(w * t, axis=0) for t in terms])
    return moments


def irradiance_at(directions: NDArray, source_cube: NDArray, lights: LightList | None = None) -> NDArray:
    """E(n)/pi: the cosine-weighted mean of the cube's texels, sum L_j w_j <n.l_j> / sum w_j <n.l_j>
    (the denominator is pi up to quadrature error, which this makes exact for a constant map),
    plus the light list's (1/pi) sum_i power_i <n.l_i> exactly."""
    texel_directions, omega, radiance = cube_texels(source_cube)
    weighted = np.concatenate([radiance.astype(np.float64) * omega[:, None], omega[:, None]], axis=1)
    out = np.empty((len(directions), 3))
    step = max(1, (1 << 23) // len(omega))
    for start in range(0, len(directions), step):
        cosine = np.maximum(directions[start : start + step] @ texel_directions.T, 0.0)
        sums = cosine @ weighted
        out[start : start + step] = sums[:, :3] / sums[:, 3:]
    if lights is not None and lights.count:
        out += np.maximum(directions @ lights.directions.T, 0.0) @ lights.power / np.pi
    return out


def irradiance_in(environment: Environment, directions: NDArray, source_face: int = 32) -> NDArray:
    """E(n)/pi [n, 3] in unit directions: the brightest texels exactly (as in the prefilter), the
    rest summed over the environment resampled to `source_face` (the clamped cosine is smooth,
    so coarse texels suffice)."""
    smooth, lights = split_bright(environment)
    source = resample_to_cube(smooth, source_face)
    return irradiance_at(directions, source, lights)


def irradiance_cube(environment: Environment, face: int = 32, source_face: int = 32) -> NDArray:
    """An internal cube [6, face, face, 3] of E(n)/pi (OpenEXR's edge-sampled texels)."""
    d = envmap.unit_cube_directions(face)
    return irradiance_in(environment, d, source_face).reshape(6, face, face, 3).astype(np.float32)


def irradiance_faces(environment: Environment, face: int = 32, source_face: int = 32, mirror: bool = True) -> NDArray:
    """GPU faces [6, face, face, 3] of E(n)/pi at texel centers (pbrtool.ibl.gpu_cube)."""
    d = face_directions(face, mirror).reshape(-1, 3)
    return irradiance_in(environment, d, source_face).reshape(6, face, face, 3).astype(np.float32)
