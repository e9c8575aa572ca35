"""The reference integrator: Monte Carlo integration of the exact model (pbrtool.render.model)
against the raw environment, L_o = int f(v, l) <n.l> L(l) dl.

The environment is taken as piecewise constant over its lat-long texels (each texel's cell, in
OpenEXR's convention), which is exactly what brute-force summation integrates. Two strategies,
combined by Veach's multi-sample power heuristic; the share of environment samples grows with
the map's contrast (none for a uniform map, half for a sun, `environment_fraction`):
- BRDF sampling: a mixture of the material's lobes (GGX visible normals, Heitz 2018, for the
  specular and clear-coat lobes; cosine-weighted for diffuse and cloth);
- environment sampling: a texel with probability proportional to its brightness x solid angle,
  then a uniform direction inside its cell.
Sample points are shifted per pixel by a seeded random rotation (Cranley-Patterson), so renders
are deterministic: BRDF samples take the 2-D Hammersley set; environment samples pick their texel
by a stratified i/N and their place in its cell by the Halton pair of i (base 2, base 3). The
per-pixel standard error comes from the spread of the per-sample estimates (conservative for
stratified points). Float64.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pbrtool.ibl import envmap
from pbrtool.render.model import SurfaceModel, tangent_frame
from pbrtool.shading import brdf, sampling, vectors

__all__ = ["EnvironmentSampler", "ReferenceResult", "render_reference"]


class EnvironmentSampler:
    """A lat-long map [H, W, 3] as a piecewise-constant radiance with an importance distribution."""

    def __init__(self, image: NDArray):
        self.image = np.asarray(image, np.float64)
        self.height, self.width = image.shape[:2]
        latitude, longitude = envmap.latlong_angles(self.width, self.height)
        half_lat = 0.5 * np.pi / max(self.height - 1, 1)
        half_lon = np.pi / max(self.width - 1, 1)
        self.lat_top = np.minimum(latitude + half_lat, 0.5 * np.pi)
        self.lat_bottom = np.maximum(latitude - half_lat, -0.5 * np.pi)
        self.lon_left = np.minimum(longitude + half_lon, np.pi)
        self.lon_right = np.maximum(longitude - half_lon, -np.pi)
        self.omega = envmap.latlong_solid_angles(self.width, self.height)
        # the brightest channel of each texel, by magnitude: a signed map (ringing, which
        # pbrtool.io.environments keeps) is sampled where |L| is, so the estimate stays unbiased
        self.brightness = np.maximum(self.image.max(axis=-1), -self.image.min(axis=-1))
        weight = (self.brightness + 1e-3 * max(self.image.mean(), 1e-12)) * self.omega
        self.cdf = np.cumsum(weight.ravel())
        self.total = self.cdf[-1]
        self.probability = (weight / self.total)
        self.density = self.probability / self.omega  # the pdf per steradian in each texel's cell

    @functools.cached_property
    def fraction(self) -> float:
        """environment_fraction(self), made once (each render of a block asks)."""
        mean = float(np.sum(self.brightness * self.omega) / np.sum(self.omega))
        if mean <= 0.0:
            return 0.0
        contrast = float(self.brightness.max()) / mean
        return 0.5 * float(np.clip(np.log2(max(contrast, 1.0)) / 4.0, 0.0, 1.0))

    def texel_of(self, directions: NDArray) -> tuple[NDArray, NDArray]:
        x, y = envmap.latlong_position(directions, self.width, self.height)
        return np.clip(np.rint(y), 0, self.height - 1).astype(np.int64), np.clip(np.rint(x), 0, self.width - 1).astype(
            np.int64
        )

    def lookup(self, directions: NDArray) -> tuple[NDArray, NDArray]:
        """The radiance [..., 3] in directions and their solid-angle pdf under sample() [...]."""
        row, column = self.texel_of(directions)
        return self.image[row, column], self.density[row, column]

    def sample(self, u_texel: NDArray, u: NDArray) -> NDArray:
        """Directions: a texel by inverse CDF, then uniform in solid angle over its cell."""
        index = np.minimum(np.searchsorted(self.cdf, u_texel * self.total, side="right"), self.cdf.size - 1)
        row, column = np.divmod(index, self.width)
        s_top, s_bottom = np.sin(self.lat_top[row]), np.sin(self.lat_bottom[row])
        latitude = np.arcsin(np.clip(s_bottom + u[..., 0] * (s_top - s_bottom), -1.0, 1.0))
        longitude = self.lon_right[column] + u[..., 1] * (self.lon_left[column] - self.lon_right[column])
        c = np.cos(latitude)
        return np.stack([np.sin(longitude) * c, np.sin(latitude), np.cos(longitude) * c], axis=-1)


@dataclass
class ReferenceResult:
    radiance: NDArray  # [n, 3]
    standard_error: NDArray  # [n, 3]


def _to_world(local: NDArray, t: NDArray, b: NDArray, n: NDArray) -> NDArray:
    return local[..., :1] * t + local[..., 1:2] * b + local[..., 2:3] * n


def _to_local(world: NDArray, t: NDArray, b: NDArray, n: NDArray) -> NDArray:
    return np.stack([vectors.dot(world, t), vectors.dot(world, b), vectors.dot(world, n)], axis=-1)


class _BrdfSampler:
    """The lobe mixture of one material: sampling and its solid-angle pdf."""

    def __init__(self, model: SurfaceModel):
        s = model.inputs
        self.model = model
        lobes, weights = [], []
        if s.shading_model == "cloth":
            lobes, weights = ["cosine"], [1.0]
        else:
            if "specular" in model.lobes:
                lobes.append("specular")
                weights.append(max(float(np.mean(model.f0)), 0.04) + 0.3)
            if "diffuse" in model.lobes:
                lobes.append("cosine")
                weights.append(float(np.mean(model.diffuse_color)))
            if "clearcoat" in model.lobes:
                lobes.append("clearcoat")
                weights.append(0.25 * s.clear_coat)
            if "sheen" in model.lobes:
                lobes.append("cosine")
                weights.append(0.5 * max(s.sheen_color))
        if not lobes:
            lobes, weights = ["cosine"], [1.0]
        self.lobes = lobes
        self.weights = np.asarray(weights) / np.sum(weights)
        self.at, self.ab = brdf.anisotropic_alphas(s.alpha, s.anisotropy)
        self.coat_alpha = s.clear_coat_alpha

    def _alphas(self, lobe):
        return (self.at, self.ab) if lobe == "specular" else (self.coat_alpha, self.coat_alpha)

    def sample(self, u: NDArray, v_local: NDArray) -> NDArray:
        """Local directions for points u [..., 2]; the first coordinate also picks the lobe."""
        edges = np.concatenate([[0.0], np.cumsum(self.weights)])
        out = np.zeros(u.shape[:-1] + (3,))
        for k, lobe in enumerate(self.lobes):
            pick = (
                (u[..., 0] >= edges[k]) & (u[..., 0] < edges[k + 1])
                if k < len(self.lobes) - 1
                else u[..., 0] >= edges[k]
            )
            if not pick.any():
                continue
            uu = u[pick].copy()
            uu[:, 0] = np.clip((uu[:, 0] - edges[k]) / max(edges[k + 1] - edges[k], 1e-300), 0.0, 1 - 1e-12)
            if lobe == "cosine":
                out[pick] = sampling.sample_cosine_hemisphere(uu)
            else:
                ax, ay = self._alphas(lobe)
                h = sampling.sample_ggx_vndf(uu, v_local[pick], ax, ay)
                out[pick] = sampling.reflect(v_local[pick], h)
        return out

    def pdf(self, l_local: NDArray, v_local: NDArray) -> NDArray:
        total = np.zeros(l_local.shape[:-1])
        for weight, lobe in zip(self.weights, self.lobes):
            if lobe == "cosine":
                total += weight * sampling.pdf_cosine_hemisphere(l_local)
                continue
            ax, ay = self._alphas(lobe)
            h = v_local + l_local
            h /= np.maximum(vectors.norm(h, keepdims=True), 1e-300)
            v_dot_h = np.maximum(vectors.dot(v_local, h), 1e-300)
            total += weight * sampling.pdf_ggx_vndf(h, v_local, ax, ay) / (4.0 * v_dot_h)
        return np.where(l_local[..., 2] > 0.0, total, 0.0)


def environment_fraction(environment: EnvironmentSampler) -> float:
    """Share of samples spent on environment sampling: none for a uniform map (BRDF sampling is
    then nearly exact), half for a map whose brightest texel is 16x its mean or more (a sun):
    log2(contrast) / 8 between, the contrast being the brightest texel's brightest channel over
    the map's solid-angle mean of it."""
    return environment.fraction


def render_reference(
    model: SurfaceModel,
    n: NDArray,
    v: NDArray,
    environment: EnvironmentSampler,
    spp: int,
    seed: int | tuple[int, ...] = 0,
    chunk: int = 1 << 16,
    progress: Callable[[float], None] | None = None,
) -> ReferenceResult:
    """Outgoing radiance and its standard error [n, 3] at pixels, spp samples a pixel (`seed`:
    an int or a tuple of ints for NumPy's seed sequence); `progress(share)` gets the share of the
    pixels done as each chunk finishes."""
    count = len(n)
    out = np.zeros((count, 3))
    error = np.zeros((count, 3))
    if model.inputs.shading_model == "unlit":
        out[:] = model.emitted_color + np.asarray(model.inputs.emissive)
        if progress is not None:
            progress(1.0)
        return ReferenceResult(out, error)
    n_env = int(round(environment_fraction(environment) * spp))
    n_brdf = max(spp - n_env, 1)
    counts = (n_brdf, n_env)
    rng = np.random.default_rng(seed)
    shifts = rng.random((count, 5))
    sampler = _BrdfSampler(model)
    # each strategy's unshifted points, the same for every pixel (only the shifts differ): the BRDF
    # samples' Hammersley set; the environment samples' texel coordinates (i + 1/2)/N and, in the
    # texel's cell, the Halton pair of i (base 2, base 3). Not i/N again there: the samples a
    # texel gets are consecutive, so one coordinate would cover only that texel's share of its
    # cell, at the shift's place, and a sun's highlight would stop converging (10 % noise at 1024 spp).
    brdf_points = sampling.hammersley(n_brdf)
    index = np.arange(n_env)
    texel_points = (index + 0.5) / max(n_env, 1)
    cell_points = np.stack([sampling.radical_inverse_base2(index), sampling.radical_inverse_base3(index)], axis=-1)
    step = max(1, chunk // spp)
    for start in range(0, count, step):
        part = slice(start, min(start + step, count))
        nn, vv = n[part], v[part]
        t, b = tangent_frame(nn)
        shift = shifts[part]
        pixels = model.take(part)  # per-pixel colors of textured materials, else the model itself
        e_px, ec_px = pixels.exact_albedo_terms(np.clip(vectors.dot(nn, vv), 1e-5, 1.0))
        total = np.zeros((len(nn), 3))
        variance = np.zeros((len(nn), 3))
        for strategy, samples in enumerate(counts):
            if samples == 0:
                continue
            v_local = _to_local(vv, t, b, nn)[:, None, :].repeat(samples, axis=1)
            if strategy == 0:  # BRDF samples
                u = np.mod(brdf_points[None, :, :] + shift[:, None, :2], 1.0)
                l = _to_world(sampler.sample(u, v_local), t[:, None], b[:, None], nn[:, None])
            else:  # environment samples
                u_texel = np.mod(texel_points[None, :] + shift[:, None, 2], 1.0)
                u_cell = np.mod(cell_points[None, :, :] + shift[:, None, 3:5], 1.0)
                l = environment.sample(u_texel, u_cell)
            flat_l = l.reshape(-1, 3)
            albedo = (np.repeat(e_px, samples, axis=0), np.repeat(ec_px, samples, axis=0))
            each = pixels.take(np.repeat(np.arange(len(nn)), samples))
            f = each.evaluate(np.repeat(nn, samples, axis=0), np.repeat(vv, samples, axis=0), flat_l, albedo)
            f = f.reshape(-1, samples, 3)
            p_brdf = counts[0] * sampler.pdf(_to_local(l, t[:, None], b[:, None], nn[:, None]), v_local)
            radiance, density = environment.lookup(flat_l)
            p_env = counts[1] * density.reshape(-1, samples)
            radiance = radiance.reshape(-1, samples, 3)
            # power heuristic (beta = 2) with sample counts: w_s f L / p_s, p_s scaled by its count
            own = p_brdf if strategy == 0 else p_env
            weight = own / np.maximum(p_brdf * p_brdf + p_env * p_env, 1e-300)  # = w_s / (n_s p_s)
            estimate = f * radiance * (weight * samples)[..., None]  # per-sample estimates of this share
            total += estimate.mean(axis=1)
            if samples > 1:
                variance += estimate.var(axis=1, ddof=1) / samples
        out[part] = total
        error[part] = np.sqrt(variance)
        if progress is not None:
            progress((part.stop - part.start) / count)
    out += np.asarray(model.inputs.emissive)
    return ReferenceResult(out, error)
