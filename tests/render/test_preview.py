"""Preview integrators against closed forms: white furnace, Lambert, convergence, extremes."""

import numpy as np
import pytest

from pbrtool.ibl import dfg, envmap, procedural
from pbrtool.ibl.environment import Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.ibl.prefilter import prefilter_levels
from pbrtool.material.derived import shading_inputs
from pbrtool.material.schema import Material
from pbrtool.render import preview as preview_module
from pbrtool.render.camera import intersect_unit_sphere, primary_rays
from pbrtool.render.model import DfgTable, SurfaceModel
from pbrtool.render.preview import PreviewSettings, render_preview
from pbrtool.render.reference import EnvironmentSampler, render_reference
from pbrtool.render.split_sum import IblLighting, shade_split_sum
from tests.common import latlong_solid_angles

ROUGHNESS = [0.0, 0.25, 0.5, 0.75, 1.0]
DFG = DfgTable(dfg.bake(64, cloth=True))


def lighting(image, face=16):
    env = Environment("latlong", image)
    result = prefilter_levels(env, face, 5)
    return IblLighting(result.levels, result.roughness, sh_irradiance(env))


def sphere(cell=24):
    return intersect_unit_sphere(*primary_rays(cell, cell))


def inputs(**properties):
    return shading_inputs(Material.model_validate(properties))


WHITE = procedural.uniform(32, 16)


@pytest.mark.parametrize("roughness", ROUGHNESS)
def test_white_furnace_fast(roughness):
    """f0 = 1 in a uniform environment of 1: every pixel is 1 with energy compensation."""
    hits = sphere()
    model = SurfaceModel(inputs(metallic=1, baseColor=[1, 1, 1], roughness=roughness), DFG)
    value = shade_split_sum(model, hits.normal, hits.view, lighting(WHITE))
    assert np.max(np.abs(value - 1)) < 1e-3


@pytest.mark.parametrize("roughness", ROUGHNESS)
def test_white_furnace_reference(roughness):
    """Every pixel within 1e-3 at 2048 spp (measured worst: 8e-4 at r = 1). At 512 spp the mean
    is within 1.5e-4 but single pixels reach 3.5e-3: one stratum in 512 whose visible-normal
    sample reflects below the horizon contributes 0 with weight 1/512."""
    hits = sphere(16)
    model = SurfaceModel(inputs(metallic=1, baseColor=[1, 1, 1], roughness=roughness), DFG)
    result = render_reference(model, hits.normal, hits.view, EnvironmentSampler(WHITE), spp=2048)
    assert np.max(np.abs(result.radiance - 1)) < 1e-3


@pytest.mark.parametrize("roughness", [0.25, 0.5, 1.0])
def test_without_energy_compensation_the_loss_is_one_minus_y(roughness):
    hits = sphere()
    model = SurfaceModel(inputs(metallic=1, baseColor=[1, 1, 1], roughness=roughness), DFG, energy_compensation=False)
    value = shade_split_sum(model, hits.normal, hits.view, lighting(WHITE))
    n_dot_v = np.clip(hits.normal[:, 2], 1e-5, 1)
    y_table = DFG.lookup(n_dot_v, roughness)[:, 1]  # what a real-time renderer reads
    assert np.allclose(value[:, 0], y_table, atol=1e-4)
    # and the table is the integral: within its interpolation error (it clamps at r = 1 - 1/128)
    assert np.allclose(value[:, 0], dfg.evaluate(n_dot_v, roughness)[:, 1], atol=1e-2)


def test_lambert_only_gives_base_color():
    hits = sphere()
    model = SurfaceModel(inputs(baseColor=[0.5, 0.7, 0.9]), DFG, lobes=("diffuse",))
    expected = np.asarray(model.inputs.diffuse_color)
    fast = shade_split_sum(model, hits.normal, hits.view, lighting(WHITE))
    assert np.allclose(fast, expected, atol=2e-3)  # SH of a texel-summed constant: ~1e-3
    reference = render_reference(model, hits.normal, hits.view, EnvironmentSampler(WHITE), spp=64)
    assert np.allclose(reference.radiance, expected, atol=1e-6)  # cosine sampling is exact here


def two_tone(width=64):
    """Radiance 2 above the horizon, 0.5 below."""
    y = envmap.latlong_directions(width, width // 2)[..., 1]
    return np.repeat(np.where(y >= 0, 2.0, 0.5)[..., None], 3, axis=-1).astype(np.float32)


def test_reference_converges_as_one_over_root_spp():
    """A Lambertian at normal n = +Z in a two-tone sky: the closed form is 1.25 (half of each
    hemisphere's cosine weight); error falls with spp and the standard error covers it."""
    model = SurfaceModel(inputs(baseColor={"linear": [1, 1, 1]}), DFG, lobes=("diffuse",))
    n = np.tile([0.0, 0.0, 1.0], (400, 1))
    v = np.tile([0.0, 0.0, 1.0], (400, 1))
    sampler = EnvironmentSampler(two_tone())
    exact = (
        np.sum(sampler.image[..., 0] * sampler.omega * np.maximum(envmap.latlong_directions(64, 32)[..., 2], 0)) / np.pi
    )
    assert exact == pytest.approx(1.25, rel=2e-2)
    errors, spread = [], []
    for spp in (8, 32, 128):
        result = render_reference(model, n, v, sampler, spp=spp, seed=1)
        errors.append(np.sqrt(np.mean((result.radiance[:, 0] - exact) ** 2)))
        spread.append(np.sqrt(np.mean(result.standard_error[:, 0] ** 2)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < errors[0] / 3  # 16x the samples: at least 1/sqrt(16) less, stratified points do better
    assert all(e <= 1.5 * s for e, s in zip(errors, spread))


def test_fast_matches_reference_where_split_sum_is_good():
    """Low roughness, looking straight on: the split-sum approximation is close to the truth."""
    image = procedural.sky_with_sun(128)
    image = np.minimum(image, 50.0)  # no sub-texel sun: compare the integrators, not the sun's aliasing
    cell = 32
    hits = intersect_unit_sphere(*primary_rays(cell, cell))
    center = hits.normal[:, 2] > 0.9
    model = SurfaceModel(inputs(metallic=1, baseColor=[0.9, 0.9, 0.9], roughness=0.2), DFG)
    fast = shade_split_sum(model, hits.normal, hits.view, lighting(image, 64))
    reference = render_reference(model, hits.normal, hits.view, EnvironmentSampler(image), spp=256).radiance
    relative = np.abs(fast - reference)[center].max(axis=1) / reference[center].max(axis=1)
    assert np.median(relative) < 0.05


def test_mirror_reflects_the_environment():
    image = two_tone(256)
    hits = sphere(32)
    model = SurfaceModel(inputs(metallic=1, baseColor=[1, 1, 1], roughness=0), DFG)
    value = shade_split_sum(model, hits.normal, hits.view, lighting(image, 64))
    r = 2 * hits.normal[:, 2:3] * hits.normal - hits.view
    away = np.abs(r[:, 1]) > 0.2  # not at the horizon's edge
    expected = np.where(r[:, 1] >= 0, 2.0, 0.5)
    assert np.allclose(value[away, 0], expected[away], rtol=0.05)


@pytest.mark.parametrize("mode", ["fast", "reference"])
@pytest.mark.parametrize("image", ["black", "sun"])
def test_extremes_are_finite(mode, image):
    env = np.zeros((16, 32, 3), np.float32) if image == "black" else procedural.sky_with_sun(64, sun_radiance=1e5)
    materials = [
        inputs(roughness=0),
        inputs(roughness=1, metallic=1, baseColor=[1, 1, 1]),
        inputs(clearCoat=1, anisotropy=0.8, baseColor=[0.5, 0.5, 0.5]),
        inputs(shadingModel="cloth", baseColor=[0.5, 0.3, 0.3]),
        inputs(shadingModel="unlit"),
    ]
    settings = PreviewSettings(cell=16, columns=5, mode=mode, spp=8)
    ibl = lighting(env) if mode == "fast" else None
    result = render_preview(materials, settings, env, DFG, ibl)
    assert np.all(np.isfinite(result.radiance)) and np.all(result.radiance >= 0)
    if image == "black":
        lit = result.radiance[:, : 4 * 16][result.sphere_mask[:, : 4 * 16]]
        assert np.all(lit == 0)


def test_zero_weight_lobes_are_not_modelled():
    assert SurfaceModel(inputs(metallic=1, baseColor=[1, 1, 1]), DFG).lobes == ("specular",)
    assert SurfaceModel(inputs(baseColor=[0.5] * 3), DFG).lobes == ("specular", "diffuse")
    assert "clearcoat" in SurfaceModel(inputs(clearCoat=1), DFG).lobes
    assert SurfaceModel(inputs(shadingModel="unlit"), DFG).lobes == ()


def test_orthographic_camera_follows_design():
    origins, directions = primary_rays(4, 4)
    assert np.allclose(origins[0, 0, :2], [-1.05 + 2.1 * 0.5 / 4, 1.05 - 2.1 * 0.5 / 4])
    assert np.allclose(directions, [0, 0, -1])
    hits = intersect_unit_sphere(*primary_rays(5, 5))
    assert hits.mask[2, 2] and np.allclose(hits.normal[np.flatnonzero(hits.mask.ravel()) == 12], [0, 0, 1])


def test_lit_sheen_lobe_in_both_integrators():
    """A sheen layer on a lit material: modelled only when sheenColor is given, finite, and the
    two integrators agree in a uniform environment (where split-sum is exact up to the tables)."""
    plain = SurfaceModel(inputs(baseColor=[0.3, 0.3, 0.5], roughness=0.6), DFG)
    sheen = SurfaceModel(
        inputs(baseColor=[0.3, 0.3, 0.5], roughness=0.6, sheenColor=[0.8, 0.8, 0.8], sheenRoughness=0.5), DFG
    )
    assert "sheen" in sheen.lobes and "sheen" not in plain.lobes
    hits = sphere(16)
    fast = shade_split_sum(sheen, hits.normal, hits.view, lighting(WHITE))
    reference = render_reference(sheen, hits.normal, hits.view, EnvironmentSampler(WHITE), spp=256)
    assert np.all(np.isfinite(fast)) and np.all(np.isfinite(reference.radiance))
    center = hits.normal[:, 2] > 0.5
    assert np.allclose(fast[center].mean(axis=0), reference.radiance[center].mean(axis=0), rtol=0.02)


def test_blocks_of_rows_change_nothing_in_fast_mode(monkeypatch):
    import pbrtool.render.preview as preview

    env = procedural.sky_with_sun(64)
    materials = [inputs(roughness=0.3, metallic=1, baseColor=[0.9, 0.6, 0.3]), inputs(clearCoat=1, anisotropy=0.5)]
    settings = PreviewSettings(cell=20, columns=2)
    whole = render_preview(materials, settings, env, DFG, lighting(env)).radiance
    monkeypatch.setattr(preview, "BLOCK_PIXELS", 3 * 20)  # blocks of 3 rows, the last one of 2
    rows = []
    image = render_preview(materials, settings, env, DFG, lighting(env), progress=rows.append)
    assert np.array_equal(image.radiance, whole)
    assert rows == [3, 3] * 6 + [2, 2]  # rows of each sphere's cell, block by block


def test_error_metrics_are_rmse_max_and_psnr_over_the_mask():
    from pbrtool.render.preview import error_metrics

    reference = np.array([[[1.0, 2.0, 4.0], [8.0, 0.0, 0.0]], [[5.0, 5.0, 5.0], [1.0, 1.0, 1.0]]])
    test = reference + np.array([[[0.5, -0.5, 0.0], [3.0, 0.0, 0.0]], [[-1.0, 1.0, 0.0], [100.0, 0, 0]]])
    mask = np.array([[True, False], [True, False]])
    m = error_metrics(test, reference, mask)
    squared = [0.25, 0.25, 0.0, 1.0, 1.0, 0.0]
    assert m["rmse"] == pytest.approx(np.sqrt(np.mean(squared))) and m["max_error"] == 1.0
    assert m["peak"] == 5.0 and m["psnr_db"] == pytest.approx(20 * np.log10(5.0 / np.sqrt(np.mean(squared))))
    same = error_metrics(reference, reference, mask)
    assert same["rmse"] == 0.0 and same["psnr_db"] == float("inf")
    dark = error_metrics(reference * 0 + 1, reference * 0, mask)
    assert dark["peak"] == 0.0 and dark["psnr_db"] == float("inf") and dark["rmse"] == 1.0
    empty = error_metrics(test, reference, np.zeros((2, 2), bool))
    assert empty == {"rmse": 0.0, "max_error": 0.0, "psnr_db": float("inf"), "peak": 0.0}


def test_cloth_specular_albedo_is_the_cloth_dfg_times_the_sheen_color():
    """Filament.md "Cloth model": the specular term's albedo is DFG_cloth(NoV, roughness) f0, f0 the sheen color."""
    model = SurfaceModel(inputs(shadingModel="cloth", roughness=0.6, sheenColor={"linear": [0.2, 0.5, 0.8]}), DFG)
    n_dot_v = np.array([0.1, 0.5, 0.9])
    expected = dfg.evaluate(n_dot_v, 0.6, cloth=True)[:, 2:3] * np.array([0.2, 0.5, 0.8])
    assert np.allclose(model.cloth_albedo(n_dot_v), expected, atol=2e-3)  # a 64^2 table, bilinear


def test_clear_coat_in_the_brdf_is_the_coat_lobe_over_the_attenuated_base():
    """Filament.md "Clear coat": f = f_base (1 - Fc) + D(a_c) V_Kelemen Fc, Fc Schlick with f0 = 0.04;
    at n = v = l: D = 1/(pi a^2), V = 1/4, Fc = 0.04 clearCoat, all written out here."""
    n = np.array([[0.0, 0.0, 1.0]])
    plain = SurfaceModel(inputs(baseColor={"linear": [0.5, 0.5, 0.5]}, roughness=0.6), DFG).evaluate(n, n, n)
    for coat, coat_roughness in ((1.0, 0.3), (0.5, 0.8)):
        coated = SurfaceModel(inputs(baseColor={"linear": [0.5, 0.5, 0.5]}, roughness=0.6, clearCoat=coat,
                                     clearCoatRoughness=coat_roughness), DFG).evaluate(n, n, n)
        fc, alpha = 0.04 * coat, coat_roughness**2
        assert np.allclose(coated, plain * (1 - fc) + fc / (np.pi * alpha**2) / 4, rtol=1e-9)


def test_perspective_rays_frame_the_sphere_like_the_orthographic_camera():
    """Eye on +z at d with the unit sphere's silhouette at 1/1.05 of the half-width in tangent space:
    asin(1/d) = atan(tan(fov/2) / 1.05); each ray leaves the eye towards its pixel's point on the image
    plane, at atan(r tan(fov/2) / 1.05) from -z for a pixel r half-extents from the center."""
    from pbrtool.render import camera

    assert camera.HALF_EXTENT == 1.05
    for fov in (20.0, 40.0, 90.0, 120.0):
        origins, directions = camera.primary_rays(8, 6, fov)
        half = np.tan(np.radians(fov) / 2)
        d = origins[0, 0, 2]
        assert np.allclose(origins, [0, 0, d]) and np.arcsin(1 / d) == pytest.approx(np.arctan(half / 1.05))
        assert np.allclose(np.linalg.norm(directions, axis=-1), 1)
        x = -1.05 + 2.1 * (np.arange(8) + 0.5) / 8
        y = 1.05 - 2.1 * (np.arange(6) + 0.5) / 6
        r = np.hypot(*np.meshgrid(x, y))
        assert np.allclose(np.arccos(-directions[..., 2]), np.arctan(r * half / 1.05))
        assert np.allclose(np.sign(directions[..., 0]), np.sign(x)[None, :])
        assert np.allclose(np.sign(directions[..., 1]), np.sign(y)[:, None])


def test_heatmap_scale_rounds_up_to_one_two_or_five():
    from pbrtool.render.heatmap import nice_maximum

    assert [nice_maximum(np.full(10, v)) for v in (0.07, 0.3, 1.0, 3.2, 7.0)] == pytest.approx([0.1, 0.5, 1, 5, 10])
    assert nice_maximum(np.zeros(5)) == 1.0 and nice_maximum(np.zeros(0)) == 1.0
    assert nice_maximum(np.r_[np.zeros(1000), 4.0]) == 5.0  # the 99th percentile is 0: the maximum sets it


def test_preview_reports_progress_and_masks_the_spheres_in_both_modes():
    """Progress counts every row of every cell once; the sphere mask is the disk, not the cell."""
    for mode in ("fast", "reference"):
        done = []
        settings = PreviewSettings(cell=16, columns=2, mode=mode, spp=4)
        image = render_preview([inputs(roughness=0.5), inputs(metallic=1)], settings, WHITE, DFG,
                               lighting(WHITE) if mode == "fast" else None, progress=done.append)
        assert sum(done) == pytest.approx(2 * 16), mode
        mask = image.sphere_mask
        assert mask.shape == (16, 32) and not mask[0, 0] and mask[8, 8] and mask[8, 24]
        assert 0.6 < mask.mean() < 0.75  # pi / (4 1.05^2) = 0.71 of each cell


def test_reference_mode_on_two_workers_gives_the_same_bytes(monkeypatch):
    """Reference blocks shaded by two processes or by this one: each block's seed is its own,
    so the radiance and its standard error are the same to the byte (two spheres, one unlit: a block
    with no lit pixel)."""
    env = procedural.sky_with_sun(64)
    materials = [inputs(baseColor=[0.5, 0.4, 0.3], roughness=0.4), inputs(shadingModel="unlit")]
    one = render_preview(materials, PreviewSettings(cell=16, columns=2, mode="reference", spp=4), env, DFG)
    done, shares = [], []
    real_share = preview_module.share_work
    monkeypatch.setattr(preview_module, "share_work",
                        lambda count, work, jobs, done: shares.append(jobs) or real_share(count, work, jobs, done))
    two = render_preview(materials, PreviewSettings(cell=16, columns=2, mode="reference", spp=4, jobs=2), env, DFG,
                         progress=done.append)
    assert shares == [2] and sum(done) == 2 * 16  # two processes; every row of both cells reported once
    assert one.radiance.tobytes() == two.radiance.tobytes()
    assert one.standard_error.tobytes() == two.standard_error.tobytes()
    assert one.radiance[one.sphere_mask].max() > 0
    # float32 images either way (half the memory of float64), and shared without a progress bar too
    assert one.radiance.dtype == two.radiance.dtype == two.standard_error.dtype == np.float32
    quiet = render_preview(materials, PreviewSettings(cell=16, columns=2, mode="reference", spp=4, jobs=2), env, DFG)
    assert quiet.radiance.tobytes() == one.radiance.tobytes()


@pytest.mark.parametrize("jobs", [1, 2])
def test_reference_progress_counts_the_rows_where_no_sphere_shows(monkeypatch, jobs):
    """Blocks of one row: a 64-pixel cell's top and bottom rows miss the sphere (it spans 1 / 1.05
    of the cell), and they are reported as done like the others, shaded here or shared."""
    monkeypatch.setattr(preview_module, "BLOCK_PIXELS", 64)
    done = []
    image = render_preview([inputs(roughness=0.5)], PreviewSettings(cell=64, mode="reference", spp=1, jobs=jobs),
                           WHITE, DFG, progress=done.append)
    assert not image.sphere_mask[0].any() and image.sphere_mask[32].any()
    assert sum(done) == pytest.approx(64)


def test_reference_mode_reads_a_cube_environment_as_its_latlong_map():
    """A constant cube of 0.5 and a constant lat-long map of 0.5 light a sphere alike (within the noise)."""
    materials = [inputs(baseColor=[0.8, 0.8, 0.8], roughness=0.5)]
    settings = PreviewSettings(cell=16, mode="reference", spp=16)
    cube = render_preview(materials, settings, Environment("cube", np.full((6, 8, 8, 3), 0.5, np.float32)), DFG)
    latlong = render_preview(materials, settings, Environment("latlong", np.full((16, 32, 3), 0.5, np.float32)), DFG)
    mask = cube.sphere_mask
    assert cube.radiance[mask].mean() == pytest.approx(latlong.radiance[mask].mean(), rel=0.02)
    assert cube.radiance[mask].mean() > 0.2


def test_the_share_of_environment_samples_grows_with_the_maps_contrast():
    """None for a uniform or black map, half from a brightest texel 16x the mean up (a sun), and
    log2(contrast) / 8 between (contrast: the brightest texel's largest channel over the mean's)."""
    from pbrtool.render.reference import environment_fraction

    assert environment_fraction(EnvironmentSampler(np.full((8, 16, 3), 0.5, np.float32))) == 0.0
    assert environment_fraction(EnvironmentSampler(np.zeros((8, 16, 3), np.float32))) == 0.0
    assert environment_fraction(EnvironmentSampler(procedural.sky_with_sun(64))) == 0.5
    image = np.full((8, 16, 3), 0.25, np.float32)
    image[3, 5] = [1.2, 0.3, 0.1]
    omega = latlong_solid_angles(16, 8)
    mean = float((image.max(-1) * omega).sum() / omega.sum())
    contrast = 1.2 / mean
    assert 2 < contrast < 16
    assert environment_fraction(EnvironmentSampler(image)) == pytest.approx(np.log2(contrast) / 8, rel=1e-6)


def test_a_perspective_preview_sees_the_sphere_through_the_perspective_camera():
    """The perspective camera frames the sphere as the orthographic one does (the same silhouette) but
    sees it from a finite distance: other normals and views, so another picture under a sky."""
    env = procedural.sky_with_sun(64)
    materials = [inputs(baseColor=[0.5, 0.4, 0.3], roughness=0.4)]
    perspective = render_preview(materials, PreviewSettings(cell=24, fov_deg=40.0), env, DFG, lighting(env))
    orthographic = render_preview(materials, PreviewSettings(cell=24), env, DFG, lighting(env))
    assert np.array_equal(perspective.sphere_mask, intersect_unit_sphere(*primary_rays(24, 24, 40.0)).mask)
    mask = perspective.sphere_mask
    assert np.abs(perspective.radiance[mask] - orthographic.radiance[mask]).max() > 0.01


def test_reference_seeds_make_the_noise_and_progress_counts_rows_in_both_modes():
    env = procedural.sky_with_sun(64)
    materials = [inputs(baseColor=[0.5, 0.4, 0.3], roughness=0.4)]
    renders, calls = {}, {}
    for name, mode, seed in (("a", "reference", 1), ("b", "reference", 1), ("c", "reference", 2), ("fast", "fast", 0)):
        calls[name] = []
        renders[name] = render_preview(materials, PreviewSettings(cell=16, mode=mode, spp=4, seed=seed), env, DFG,
                                       lighting(env) if mode == "fast" else None, progress=calls[name].append)
    assert renders["a"].radiance.tobytes() == renders["b"].radiance.tobytes()
    assert renders["a"].radiance.tobytes() != renders["c"].radiance.tobytes()
    assert sum(calls["a"]) == pytest.approx(sum(calls["fast"])) and sum(calls["fast"]) > 0


def test_reference_blocks_shaded_in_parts_report_their_share_of_rows(monkeypatch):
    """With 16-pixel parts (a 64-sample chunk at 4 spp), a block's rows are reported in shares as
    its parts finish; the shares add up to the cell's 16 rows."""
    from functools import partial

    monkeypatch.setattr(preview_module, "render_reference", partial(render_reference, chunk=64))
    done = []
    render_preview([inputs(roughness=0.5)], PreviewSettings(cell=16, mode="reference", spp=4), WHITE, DFG,
                   progress=done.append)
    assert sum(done) == pytest.approx(16) and any(share != int(share) for share in done)


def test_psnr_is_the_peak_over_the_rms_error_in_decibels():
    from pbrtool.render.preview import error_metrics

    reference = np.array([[0.5, 0.2], [0.1, 0.3]])
    test = reference + np.array([[0.05, -0.05], [0.05, -0.05]])
    metrics = error_metrics(test, reference, np.ones((2, 2), bool))
    assert metrics["rmse"] == pytest.approx(0.05) and metrics["peak"] == 0.5
    assert metrics["psnr_db"] == pytest.approx(20.0) and metrics["max_error"] == pytest.approx(0.05)
    assert error_metrics(reference, reference, np.ones((2, 2), bool))["psnr_db"] == float("inf")


def test_the_reference_of_an_unlit_material_is_its_colour_plus_emission_without_noise():
    model = SurfaceModel(inputs(shadingModel="unlit", baseColor={"linear": [0.2, 0.3, 0.4]},
                                emissive=[0.5, 0.0, 0.25]), DFG)
    n = np.tile([0.0, 0.0, 1.0], (5, 1))
    calls = []
    result = render_reference(model, n, n, EnvironmentSampler(WHITE), 4, progress=calls.append)
    assert np.allclose(result.radiance, [0.7, 0.3, 0.65]) and calls == [1.0]
    assert result.standard_error.shape == (5, 3) and not result.standard_error.any()


def test_the_reference_integrator_on_a_map_with_a_bright_texel():
    """A white Lambertian (diffuse lobe only: f = 1/pi) under a dim 32 x 16 map with one texel
    20,000x brighter: radiance (1/pi) sum L w max(n.l, 0) over the texels, written out here (each
    texel's cell integrated at its center). 256 samples: measured within 0.85 % at every lit normal."""
    image = np.full((16, 32, 3), 0.01, np.float32)
    image[5, 10] = 200.0
    model = SurfaceModel(inputs(baseColor={"linear": [1, 1, 1]}), DFG, lobes=("diffuse",))
    d = envmap.latlong_directions(32, 16).reshape(-1, 3)
    sun = d[5 * 32 + 10]
    rng = np.random.default_rng(9)
    n = sun + 0.5 * rng.normal(size=(12, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    power = image.reshape(-1, 3).astype(np.float64) * latlong_solid_angles(32, 16).reshape(-1, 1)
    expected = np.maximum(n @ d.T, 0) @ power / np.pi
    result = render_reference(model, n, n, EnvironmentSampler(image), 256, seed=3)
    lit = expected[:, 0] > 0.1
    assert lit.sum() >= 6
    assert np.abs(result.radiance[lit] / expected[lit] - 1).max() < 0.02


@pytest.mark.parametrize("row, column", [(3, 5), (7, 15), (0, 0), (4, 0)])
def test_environment_samples_pick_a_texel_by_its_weight_then_a_uniform_point_of_its_cell(row, column):
    """A map whose only light is one texel: the texel holds 99 % of the sampling weight (dark texels
    keep a floor of 1e-3 the mean), so u_texel from 0.05 to 0.95 picks it, and each sample lies in its
    cell (half cells on the edges) at sin(latitude) and longitude linear in the two cell coordinates
    (uniform in solid angle); cell edges written out here."""
    h, w = 8, 16
    image = np.zeros((h, w, 3), np.float32)
    image[row, column] = 1.0
    sampler = EnvironmentSampler(image)
    k = 7
    u_texel = np.linspace(0.05, 0.95, k)[:, None].repeat(k * k, 1)
    a, b = np.meshgrid((np.arange(k) + 0.5) / k, (np.arange(k) + 0.5) / k)
    u = np.broadcast_to(np.stack([a.ravel(), b.ravel()], -1), (k, k * k, 2))
    d = sampler.sample(u_texel, u)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    lat, lon = np.pi / 2 - np.pi * row / (h - 1), np.pi - 2 * np.pi * column / (w - 1)
    half_lat, half_lon = np.pi / (2 * (h - 1)), np.pi / (w - 1)
    top, bottom = min(lat + half_lat, np.pi / 2), max(lat - half_lat, -np.pi / 2)
    left, right = min(lon + half_lon, np.pi), max(lon - half_lon, -np.pi)
    sin_lat = d[..., 1]
    longitude = np.arctan2(d[..., 0], d[..., 2])
    if column == 0:  # the cell at longitude +pi: atan2 may return -pi for its edge
        longitude = np.where(longitude < 0, longitude + 2 * np.pi, longitude)
    assert np.allclose(sin_lat, np.sin(bottom) + u[..., 0] * (np.sin(top) - np.sin(bottom)), atol=1e-12)
    assert np.allclose(longitude, right + u[..., 1] * (left - right), atol=1e-9)


def test_a_direction_reads_the_texel_whose_cell_holds_it():
    """Each texel's own direction, first and last rows and columns included, finds that texel."""
    h, w = 8, 16
    sampler = EnvironmentSampler(np.arange(h * w * 3, dtype=np.float32).reshape(h, w, 3))
    d = envmap.latlong_directions(w, h)[1:-1].reshape(-1, 3)  # the poles' rows are one direction each
    rows, columns = np.mgrid[1:h - 1, 0:w]
    got_rows, got_columns = sampler.texel_of(d)
    assert np.array_equal(got_rows, rows.ravel())
    inner = (columns.ravel() > 0) & (columns.ravel() < w - 1)  # the first and last columns share longitude pi
    assert np.array_equal(got_columns[inner], columns.ravel()[inner])
    assert set(got_columns[~inner]) <= {0, w - 1}
    top, bottom = sampler.texel_of(np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]))[0]
    assert (top, bottom) == (0, h - 1)
    assert sampler.texel_of(np.array([[-1e-9, 0.0, -1.0]]))[1][0] == w - 1  # just left of -z: the last column
    assert sampler.texel_of(np.array([[1e-9, 0.0, -1.0]]))[1][0] == 0


def test_preview_images_are_float32_and_their_alpha_is_coverage_only_when_asked():
    """Radiance and alpha are float32; alpha is the spheres' coverage with settings.alpha, else 1 for
    every pixel; fast mode has no standard error, and it takes a turned environment (only the reference
    integrator needs an unturned one)."""
    env = Environment("latlong", procedural.sky_with_sun(64), rotation=30.0)
    materials = [inputs()]
    plain = render_preview(materials, PreviewSettings(cell=16), env, DFG, lighting(WHITE))
    assert plain.radiance.dtype == np.float32 and plain.alpha.dtype == np.float32
    assert (plain.alpha == 1).all() and plain.standard_error is None
    covered = render_preview(materials, PreviewSettings(cell=16, alpha=True), env, DFG, lighting(WHITE))
    assert 0 < covered.alpha.mean() < 1 and covered.alpha.max() == 1 and covered.alpha.min() == 0


@pytest.mark.parametrize("properties", [
    {"baseColor": [0.5, 0.4, 0.3], "roughness": 0.4, "clearCoat": 1, "clearCoatRoughness": 0.2,
     "sheenColor": {"linear": [0.3, 0.3, 0.3]}},
    {"metallic": 1, "baseColor": [0.9, 0.9, 0.9], "roughness": 0.3, "anisotropy": 0.7},
    {"shadingModel": "cloth", "baseColor": [0.5, 0.3, 0.3]},
])
def test_the_brdf_samplers_pdf_is_the_density_of_its_samples(properties):
    """E[cos / pdf] over the sampler's own directions is the integral of cos over the hemisphere, pi,
    when pdf is the density the samples are drawn with (every mixture here has a cosine lobe or
    covers the hemisphere, so cos / pdf is bounded); 65,536 stratified samples: within 1 %."""
    from pbrtool.render.reference import _BrdfSampler
    from pbrtool.shading.sampling import hammersley

    model = SurfaceModel(inputs(**properties), DFG)
    sampler = _BrdfSampler(model)
    v = np.array([0.6, 0.0, 0.8])
    u = hammersley(1 << 16)
    l = sampler.sample(u, np.broadcast_to(v, (len(u), 3)))
    pdf = sampler.pdf(l, np.broadcast_to(v, (len(u), 3)))
    above = l[:, 2] > 0
    estimate = np.sum(l[above, 2] / pdf[above]) / len(u)
    assert estimate == pytest.approx(np.pi, rel=0.01)


def test_environment_samples_are_a_halton_set_rotated_by_independent_shifts(monkeypatch):
    """Cranley-Patterson (1976) rotation, as reference.py says: a pixel's environment samples are the
    points ((k + 0.5)/N, radical_inverse_2(k), radical_inverse_3(k)), k < N, each coordinate
    shifted by its own uniform random number. So within a pixel the points minus the first are
    those of the unshifted set, and across pixels the differences between two coordinates' shifts
    are spread over [0, 1)."""
    seen = []
    sample = EnvironmentSampler.sample
    monkeypatch.setattr(EnvironmentSampler, "sample", lambda self, u_texel, u: seen.append((u_texel, u))
                        or sample(self, u_texel, u))
    model = SurfaceModel(inputs(baseColor=[0.5, 0.5, 0.5], roughness=0.5), DFG)
    n = np.tile([0.0, 0.0, 1.0], (200, 1))
    render_reference(model, n, n, EnvironmentSampler(procedural.sky_with_sun(64)), spp=32)
    u_texel, u_cell = seen[0]
    points = np.concatenate([u_texel[..., None], u_cell], axis=-1)  # [pixels, N, 3]
    count = points.shape[1]
    k = np.arange(count)
    radical = np.array([int(f"{i:032b}"[::-1], 2) / 2**32 for i in k])
    radical_3 = np.array([sum(int(d) * 3.0 ** -(place + 1) for place, d in enumerate(reversed(np.base_repr(i, 3))))
                          for i in k])
    unshifted = np.stack([(k + 0.5) / count, radical, radical_3], axis=-1)
    offset = (points - points[:, :1]) - (unshifted - unshifted[:1])
    assert np.abs(np.mod(offset + 0.5, 1.0) - 0.5).max() < 1e-9  # equal up to whole turns
    shifts = np.mod(points[:, 0] - unshifted[0], 1.0)  # [pixels, 3]
    for a, b in ((0, 1), (1, 2), (0, 2)):
        differences = np.mod(shifts[:, a] - shifts[:, b], 1.0)
        assert np.histogram(differences, bins=4, range=(0, 1))[0].min() > 25  # 50 expected in each


def test_a_suns_highlight_converges_with_the_samples():
    """The noise of a polished metal's highlight of a 1.5-degree sun (two seeds' difference) falls
    to under a fifth from 64 to 1024 spp (1/sqrt: a quarter; the stratified points do better, 6 %
    measured). The environment samples once reused i/N, the texel's coordinate, inside the
    texel's cell: a texel's samples, being consecutive, then covered only its share of the cell,
    and this noise only halved (53 %)."""
    image = procedural.sky_with_sun(256)
    sun = procedural.direction_from_angles(30.0, 40.0)
    view = np.array([0.0, 0.0, 1.0])
    middle = (sun + view) / np.linalg.norm(sun + view)  # the mirror direction's normal
    rng = np.random.default_rng(5)
    n = middle + 0.01 * rng.normal(size=(64, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    v = np.tile(view, (64, 1))
    model = SurfaceModel(inputs(baseColor={"linear": [1, 1, 1]}, metallic=1.0, roughness=0.2), DFG)
    sampler = EnvironmentSampler(image)

    def noise(spp):
        a, b = (render_reference(model, n, v, sampler, spp=spp, seed=seed).radiance for seed in (1, 2))
        return np.sqrt(np.mean((a - b) ** 2))

    assert noise(1024) < 0.2 * noise(64)


def test_two_samples_half_a_turn_apart_give_the_two_tone_skys_exact_mean_and_spread():
    """At 2 spp the cosine samples (Hammersley (0, 0) and (1/2, 1/2), one shift) are half a turn apart
    in azimuth, so at n = +Z one sees each half of the two-tone sky (2 above y = 0, 0.5 below):
    estimates 2 and 0.5 for a white Lambertian, the exact 1.25, and a standard error of
    sqrt(sum (x - 1.25)^2 / (2 - 1) / 2) = 0.75. At n = +Y both see the bright half: 2, error 0.
    At 1 spp the one estimate is 2 or 0.5, with no spread to report."""
    model = SurfaceModel(inputs(baseColor={"linear": [1, 1, 1]}), DFG, lobes=("diffuse",))
    sampler = EnvironmentSampler(two_tone())
    n = np.concatenate([np.tile([0.0, 0.0, 1.0], (100, 1)), np.tile([0.0, 1.0, 0.0], (100, 1))])
    two = render_reference(model, n, n, sampler, spp=2, seed=3)
    assert np.allclose(two.radiance[:100], 1.25, rtol=1e-12)
    assert np.allclose(two.standard_error[:100], 0.75, rtol=1e-12)
    assert np.allclose(two.radiance[100:], 2.0, rtol=1e-12) and np.all(two.standard_error[100:] < 1e-12)
    one = render_reference(model, n[:100], n[:100], sampler, spp=1, seed=3)
    assert set(np.round(one.radiance[:, 0], 12)) == {0.5, 2.0} and np.all(one.standard_error == 0)


def test_a_pixels_samples_split_between_the_strategies_add_up_to_spp(monkeypatch):
    """A sun's sky takes half of the 32 samples for the environment (environment_fraction): 16 + 16."""
    from pbrtool.render.reference import _BrdfSampler

    counts = []
    brdf_sample, environment_sample = _BrdfSampler.sample, EnvironmentSampler.sample
    monkeypatch.setattr(_BrdfSampler, "sample", lambda self, u, v: counts.append(("brdf", u.shape[1]))
                        or brdf_sample(self, u, v))
    monkeypatch.setattr(EnvironmentSampler, "sample", lambda self, u_texel, u: counts.append(("env", u.shape[1]))
                        or environment_sample(self, u_texel, u))
    n = np.tile([0.0, 0.0, 1.0], (10, 1))
    model = SurfaceModel(inputs(baseColor=[0.5, 0.5, 0.5], roughness=0.5), DFG)
    render_reference(model, n, n, EnvironmentSampler(procedural.sky_with_sun(64)), spp=32)
    assert counts == [("brdf", 16), ("env", 16)]


def test_the_reference_reports_each_parts_share_of_the_pixels_once():
    n = np.tile([0.0, 0.0, 1.0], (40, 1))
    shares = []
    model = SurfaceModel(inputs(roughness=0.5), DFG)
    render_reference(model, n, n, EnvironmentSampler(WHITE), spp=4, chunk=64, progress=shares.append)
    assert shares == [16 / 40, 16 / 40, 8 / 40]


def test_an_emissive_surface_in_the_dark_shows_its_emission():
    """No light: the reference is the emission alone (Filament: emissive is added to the lit colour)."""
    model = SurfaceModel(inputs(baseColor=[0.8, 0.8, 0.8], emissive=[0.5, 0.25, 0.0]), DFG)
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    dark = EnvironmentSampler(np.zeros((16, 32, 3), np.float32))
    assert np.array_equal(render_reference(model, n, n, dark, spp=4).radiance, np.tile([0.5, 0.25, 0.0], (4, 1)))


def test_a_normal_tilted_from_the_viewer_reads_the_albedo_at_grazing(monkeypatch):
    """Normal maps can turn n away from v: the energy terms are read at NoV = 1e-5, as the BRDF is."""
    seen = []
    exact = SurfaceModel.exact_albedo_terms
    monkeypatch.setattr(SurfaceModel, "exact_albedo_terms", lambda self, nov: seen.append(np.array(nov))
                        or exact(self, nov))
    model = SurfaceModel(inputs(roughness=0.5), DFG)
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    v = np.array([[0.0, 0.6, -0.8], [0.0, 1.0, 0.0], [0.0, 0.6, 0.8]])
    render_reference(model, n, v, EnvironmentSampler(WHITE), spp=4)
    assert np.allclose(seen[0], [1e-5, 1e-5, 0.8], rtol=1e-12)


def test_the_cells_of_a_two_by_two_map_cover_the_sphere():
    """The smallest lat-long map, 2 x 2: texel centres at the poles and on the meridian of longitude
    +-pi, so each cell is a quarter of the sphere: latitude 0..pi/2 or -pi/2..0 (sin uniform over the
    cell in solid angle: mean +-1/2) times longitude 0..pi or -pi..0 (mean +-pi/2)."""
    sampler = EnvironmentSampler(np.ones((2, 2, 3)))
    edges = np.concatenate([[0.0], sampler.cdf]) / sampler.total
    grid = (np.arange(50) + 0.5) / 50
    u = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
    for index, (sin_mean, longitude_mean) in enumerate([(0.5, np.pi / 2), (0.5, -np.pi / 2), (-0.5, np.pi / 2),
                                                         (-0.5, -np.pi / 2)]):
        l = sampler.sample(np.full(len(u), 0.5 * (edges[index] + edges[index + 1])), u)
        assert np.mean(l[:, 1]) == pytest.approx(sin_mean, abs=1e-9)
        assert np.mean(np.arctan2(l[:, 0], l[:, 2])) == pytest.approx(longitude_mean, abs=1e-9)


def test_black_texels_keep_a_small_probability_and_a_float32_map_samples_as_float64():
    """Every texel can be drawn (MIS needs the pdf positive where the BRDF may sample), the floor
    being 1e-3 of the mean radiance; the importance table is the same for the map in float32."""
    image = np.zeros((8, 16, 3), np.float32)
    image[2, 5] = 100.0
    sampler = EnvironmentSampler(image)
    assert np.all(sampler.probability > 0) and sampler.probability.sum() == pytest.approx(1.0, abs=1e-12)
    mean = 100.0 / (8 * 16)  # one texel of 100 in every channel
    expected = (image.max(axis=-1).astype(np.float64) + 1e-3 * mean) * sampler.omega
    assert np.allclose(sampler.probability, expected / expected.sum(), rtol=1e-12, atol=0)
    as_float64 = EnvironmentSampler(image.astype(np.float64))
    assert np.array_equal(sampler.cdf, as_float64.cdf) and sampler.image.dtype == np.float64


def test_a_lobe_that_no_point_picks_leaves_the_others_their_samples():
    """Specular + diffuse: points whose first coordinates all fall in the diffuse lobe's interval
    still get cosine-hemisphere directions (unit, upper hemisphere), none left at zero."""
    from pbrtool.render.reference import _BrdfSampler

    sampler = _BrdfSampler(SurfaceModel(inputs(baseColor=[0.8, 0.8, 0.8], roughness=0.5), DFG))
    assert sampler.lobes == ["specular", "cosine"]
    u = np.stack([np.linspace(sampler.weights[0] + 0.01, 0.99, 20), np.linspace(0.0, 0.95, 20)], axis=-1)
    l = sampler.sample(u, np.tile([0.0, 0.0, 1.0], (20, 1)))
    assert np.allclose(np.linalg.norm(l, axis=-1), 1.0) and np.all(l[:, 2] > 0)


@pytest.mark.parametrize("roughness, expected", [(0.0, 1.0), (1 - np.sqrt(0.75), 1.5), (0.5, 2.5), (1.0, 3.0)])
def test_the_prefiltered_lookup_is_linear_between_levels(roughness, expected):
    """Three constant levels 1, 2, 3 and lod = 2 r (2 - r) (Filament): r = 1 - sqrt(3/4) is lod 1/2,
    r = 1/2 is lod 3/2, between the last two levels."""
    levels = [np.full((6, size, size, 3), value, np.float32) for size, value in ((8, 1.0), (4, 2.0), (2, 3.0))]
    ibl = IblLighting(levels, np.array([0.0, 0.5, 1.0]), np.zeros((9, 3)))
    directions = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -1.0, 0.0]])
    assert np.allclose(ibl.prefiltered(directions, roughness), expected, rtol=1e-6)


def test_an_emissive_surface_under_a_black_ibl_shows_its_emission():
    model = SurfaceModel(inputs(baseColor=[0.8, 0.8, 0.8], emissive=[0.5, 0.25, 0.0]), DFG)
    black = IblLighting([np.zeros((6, 4, 4, 3), np.float32)] * 3, np.array([0.0, 0.5, 1.0]), np.zeros((9, 3)))
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    assert np.array_equal(shade_split_sum(model, n, n, black), np.tile([0.5, 0.25, 0.0], (4, 1)))


def constant_ibl(radiance: float, irradiance: float) -> IblLighting:
    """Every level `radiance`; SH with only L_00 = irradiance / Y_00 (Y_00 = 1 / (2 sqrt(pi)))."""
    sh_coefficients = np.zeros((9, 3))
    sh_coefficients[0] = irradiance * 2 * np.sqrt(np.pi)
    return IblLighting([np.full((6, 4, 4, 3), radiance, np.float32)] * 3, np.array([0.0, 0.5, 1.0]), sh_coefficients)


def test_cloth_in_the_fast_mode_is_emission_plus_sheen_plus_diffuse():
    """Filament's cloth model under constant light: emissive + DFG_cloth(NoV) sheenColor L + diffuse E."""
    model = SurfaceModel(inputs(shadingModel="cloth", baseColor=[0.5, 0.4, 0.3], sheenColor=[0.6, 0.6, 0.6],
                                roughness=0.6, emissive=[0.1, 0.0, 0.0]), DFG)
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    v = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.96, 0.28]])
    nov = v[:, 2]
    expected = (np.array([0.1, 0.0, 0.0]) + model.cloth_albedo(nov) * 2.0
                + np.asarray(model.diffuse_color) * 0.7)
    assert np.allclose(shade_split_sum(model, n, v, constant_ibl(2.0, 0.7)), expected, rtol=1e-6)


def test_the_fast_mode_reads_energy_terms_at_grazing_for_a_tilted_normal(monkeypatch):
    seen = []
    terms = SurfaceModel.albedo_terms
    monkeypatch.setattr(SurfaceModel, "albedo_terms", lambda self, nov: seen.append(np.array(nov)) or terms(self, nov))
    model = SurfaceModel(inputs(roughness=0.5), DFG)
    n = np.tile([0.0, 0.0, 1.0], (2, 1))
    shade_split_sum(model, n, np.array([[0.0, 0.6, -0.8], [0.0, 0.6, 0.8]]), constant_ibl(1.0, 1.0))
    assert np.allclose(seen[0], [1e-5, 0.8], rtol=1e-12)


def test_an_anisotropic_material_looks_up_the_bent_reflection():
    """A light that varies with direction (each cube face its own value): the specular lookup is at
    bent_reflection(n, v) (Filament's, checked in test_model), not at the plain mirror direction."""
    from pbrtool.render.split_sum import bent_reflection

    levels = [np.broadcast_to(np.arange(1.0, 7.0)[:, None, None, None], (6, 4, 4, 3)).astype(np.float32)] * 3
    ibl = IblLighting(levels, np.array([0.0, 0.5, 1.0]), np.zeros((9, 3)))
    model = SurfaceModel(inputs(metallic=1, baseColor=[1, 1, 1], roughness=0.3, anisotropy=0.9), DFG)
    rng = np.random.default_rng(41)
    v = rng.normal(size=(20, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.3
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    n = np.tile([0.0, 0.0, 1.0], (20, 1))
    e, ec = model.albedo_terms(v[:, 2])
    expected = e * ec * ibl.prefiltered(bent_reflection(model, n, v), 0.3)
    assert np.allclose(shade_split_sum(model, n, v, ibl), expected, rtol=1e-6)
    plain = e * ec * ibl.prefiltered(2 * v[:, 2:3] * n - v, 0.3)
    assert not np.allclose(expected, plain, rtol=1e-3)


def test_fast_clear_coat_and_sheen_compose_as_filament_says():
    """Constant light (levels 2, irradiance 0.7): a coat of 0.5 gives base (1 - Fc) + Fc 2 with
    Fc = 0.5 (0.04 + 0.96 (1 - NoV)^5) (Filament.md 'Clear coat', Schlick at NoV); sheen gives
    base x scaling + albedo 2 (Filament.md 'Sheen'), scaling and albedo from sheen_terms."""
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    v = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, 0.96, 0.28]])
    ibl = constant_ibl(2.0, 0.7)
    common = {"baseColor": [0.5, 0.4, 0.3], "roughness": 0.5}
    base = shade_split_sum(SurfaceModel(inputs(**common), DFG), n, v, ibl)
    coated = shade_split_sum(SurfaceModel(inputs(**common, clearCoat=0.5, clearCoatRoughness=0.2), DFG), n, v, ibl)
    fc = (0.5 * (0.04 + 0.96 * (1 - v[:, 2]) ** 5))[:, None]
    assert np.allclose(coated, base * (1 - fc) + fc * 2.0, rtol=1e-9)
    sheen_model = SurfaceModel(inputs(**common, sheenColor=[0.5, 0.5, 0.5], sheenRoughness=0.3), DFG)
    albedo, scaling = sheen_model.sheen_terms(v[:, 2])
    assert np.allclose(shade_split_sum(sheen_model, n, v, ibl), base * scaling + albedo * 2.0, rtol=1e-9)
