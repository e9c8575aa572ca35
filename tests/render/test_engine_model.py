"""What the fast mode models of Filament's shader (tests/engine checks the result in the engine):
geometric specular anti-aliasing, the dominant direction, the built-in DFG table's rows, engine
files read at texel centers, the roughness clamp of --target. Formulas written out here from
Filament's shaders (common_lighting normalFiltering, light_indirect getSpecularDominantDirection)."""

import json

import numpy as np
import pytest

from pbrtool.ibl import gpu_cube
from pbrtool.ibl.dfg import DfgQuality
from pbrtool.io.images import read_image
from pbrtool.io.ktx import write_ktx1
from pbrtool.jobs.lighting import read_ibl
from pbrtool.render.camera import intersect_unit_sphere, normal_variation, primary_rays
from pbrtool.render.model import DfgTable
from pbrtool.render.split_sum import dominant_direction, filtered_roughness
from tests.common import run_pbrtool, unit_vectors


@pytest.mark.parametrize("roughness", [0.0, 0.089, 0.3, 0.9])
@pytest.mark.parametrize("variation", [0.0, 1e-4, 3e-3, 0.5, 2.0])
def test_filtered_roughness_is_filaments_normal_filtering(roughness, variation):
    # normalFiltering: variance 0.15 x (|du|^2 + |dv|^2), kernel min(2 variance, 0.2), a^2 = saturate(a^2 + kernel)
    alpha = roughness**2
    square = min(alpha * alpha + min(2 * 0.15 * variation, 0.2), 1.0)
    assert float(filtered_roughness(roughness, variation)) == pytest.approx(square**0.25, rel=1e-12)


def test_filtered_roughness_leaves_a_flat_normal_alone_and_never_passes_one():
    r = np.linspace(0, 1, 11)
    assert np.allclose(filtered_roughness(r, 0.0), r)
    assert np.all(filtered_roughness(np.array([1.0]), 10.0) <= 1.0)


def test_the_normal_variation_is_the_change_to_the_next_pixel():
    """At the center of an orthographic 64-pixel cell, one pixel is h = 2.1/64 across: the
    normal (x, y, sqrt(1 - x^2 - y^2)) turns by about h along each axis, so the sum is about 2 h^2."""
    size, rows = 64, slice(31, 33)
    hits = intersect_unit_sphere(*primary_rays(size, size, None, rows))
    variation = normal_variation(size, size, None, rows, hits)
    h = 2.1 / size
    center = np.argmin(np.linalg.norm(hits.normal[:, :2], axis=1))
    assert variation[center] == pytest.approx(2 * h * h, rel=0.01)
    # towards the silhouette the normal turns faster
    assert variation.max() > 5 * variation[center]


def test_the_normal_variation_of_a_pixel_whose_neighbour_misses_looks_back():
    size = 32
    hits = intersect_unit_sphere(*primary_rays(size, size, None, slice(None)))
    variation = normal_variation(size, size, None, slice(None), hits)
    assert np.all(np.isfinite(variation)) and np.all(variation > 0) and variation.max() < 4.0


def test_the_dominant_direction_moves_from_the_reflection_to_the_normal():
    n = unit_vectors(50, seed=1)
    r = unit_vectors(50, seed=2)
    assert np.allclose(dominant_direction(r, n, 0.0), r)
    assert np.allclose(dominant_direction(r, n, 1.0), n)
    assert np.allclose(dominant_direction(r, n, 0.5), r + 0.25 * (n - r))  # mix(r, n, alpha^2)


def test_a_row_shift_reads_the_table_one_row_rougher():
    quality = DfgQuality("quadrature", 64)
    plain = DfgTable.on_demand(32, cloth=False, quality=quality)
    shifted = DfgTable.on_demand(32, cloth=False, quality=quality, row_shift=1.0)
    n_dot_v = np.linspace(0.05, 1.0, 9)
    assert np.array_equal(shifted.lookup(n_dot_v, 0.4), plain.lookup(n_dot_v, 0.4 + 1 / 32))
    assert not np.allclose(shifted.lookup(n_dot_v, 0.4), plain.lookup(n_dot_v, 0.4))


def test_engine_folders_are_read_as_a_gpu_samples_them(tmp_path):
    """The faces as stored, looked up at texel centers, and the same for a --no-mirror folder."""
    rng = np.random.default_rng(3)
    levels = [rng.uniform(0.1, 2.0, (6, 8 >> k, 8 >> k, 3)).astype(np.float32) for k in range(3)]
    for mirror in (True, False):
        folder = tmp_path / f"f{int(mirror)}"
        folder.mkdir()
        write_ktx1(folder / f"{folder.name}_ibl.ktx", levels, "rgb32f",
                   {"pbrtool:mirror": b"1\0" if mirror else b"0\0"})
        lighting = read_ibl(folder)
        directions = unit_vectors(100, seed=4)
        for k in range(3):
            assert np.allclose(lighting.lookup(lighting.levels[k], directions), gpu_cube.lookup(levels[k], directions))


@pytest.mark.slow
def test_preview_target_sets_the_roughness_clamp(tmp_path):
    """A roughness-0 mirror differs between the desktop clamp (0.045) and the mobile one (0.089);
    a roughness-0.5 sphere, above both, does not."""
    for name, roughness in (("mirror", 0.0), ("rough", 0.5)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"baseColor": [0.9, 0.9, 0.9], "metallic": 1,
                                                           "roughness": roughness}))
    images = {}
    for name in ("mirror", "rough"):
        for target in ("desktop", "mobile"):
            result = run_pbrtool("preview", f"{name}.json", "--env", "sky", "--size", 512, "--target", target,
                                 "-o", f"{name}_{target}.exr", "--no-png", "-q", cwd=tmp_path)
            assert result.returncode == 0, result.stderr
            images[name, target] = read_image(tmp_path / f"{name}_{target}.exr")[0]
    assert np.abs(images["mirror", "desktop"] - images["mirror", "mobile"]).max() > 1e-3
    assert np.array_equal(images["rough", "desktop"], images["rough", "mobile"])
