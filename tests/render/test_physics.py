"""The rendered numbers against closed forms and independent references: SH
band factors, a Lambertian sphere under a sun, the sun's colour, the exposure and tone curve of
the PNG, the clear coat's attenuation of the base, the anisotropic lobe's orientation, the
furnace at f0 = 0.5 with the DFG terms of tests/ibl/dfg_reference.py, --compare's reference
light, the camera exposure formula and Burley's diffuse. Each reference is written here from its
equation (or is a published constant); none comes from the code under test."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pbrtool.ibl.environment import Environment
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.jobs.preview import PreviewOptions, preview
from pbrtool.render.tonemap import aces_filmic, ev100_from_camera, exposure_from_ev100, metered_ev100, to_srgb8
from pbrtool.shading.brdf import fd_burley
from pbrtool.shading.sh import evaluate
from tests.common import PBRTOOL, latlong_directions
from tests.ibl.dfg_reference import reference_dfg

CELL = 64
TABLE_NOV_MAX = 127.5 / 128  # the fast mode reads the engine's 128-texel DFG table: NoV = 1 reads its last center
DFG_TABLE = 2e-3  # relative error of bilinear DFG table lookups
SH_QUADRATURE = 2e-3  # SH projection of a 512 x 256 map vs the closed form


def material(tmp_path: Path, name: str, **properties) -> Path:
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(properties))
    return path


def render(tmp_path, materials, **options):
    settings = PreviewOptions(materials=[str(m) for m in materials], size=CELL, output=None, **options)
    return preview(settings)


def center(image: np.ndarray, column: int = 0) -> np.ndarray:
    """The pixel at the middle of a cell (n = v = +z to within half a pixel)."""
    return image[CELL // 2, column * CELL + CELL // 2]


def pixel_normal(i: int, j: int) -> np.ndarray:
    """The normal of pixel (row j, column i) of a cell, orthographic camera (DESIGN.md)."""
    x = -1.05 + 2.1 * (i + 0.5) / CELL
    y = 1.05 - 2.1 * (j + 0.5) / CELL
    return np.array([x, y, math.sqrt(1 - x * x - y * y)])


# SH --------------------------------------------------------------------------------------------

def test_sh_irradiance_has_the_exact_band_factors():
    """L = 1 + a z + b P2(z) (zonal bands 0, 1, 2): E/pi = 1 + (2/3) a n_z + (1/4) b P2(n_z)
    (Ramamoorthi and Hanrahan 2001: A_l / pi = 1, 2/3, 1/4)."""
    d = latlong_directions(512, 256)
    z = d[..., 2]
    p2 = 0.5 * (3 * z * z - 1)
    image = np.repeat((1 + 0.5 * z + 0.8 * p2)[..., None], 3, axis=-1).astype(np.float32)
    coefficients = sh_irradiance(Environment("latlong", image))
    n = np.random.default_rng(0).normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    expected = 1 + (2 / 3) * 0.5 * n[:, 2] + 0.25 * 0.8 * 0.5 * (3 * n[:, 2] ** 2 - 1)
    assert np.abs(evaluate(coefficients, n)[:, 0] - expected).max() < SH_QUADRATURE


# the sun ---------------------------------------------------------------------------------------

def test_a_lambertian_sphere_under_a_sun(tmp_path):
    """rho/pi E <n.l> (1 - E_spec(NoV)) at the center pixel (n = v = l: Schlick's F is f0 = 0 there,
    no specular); the luminance, since the sun's colour has unit luminance."""
    m = material(tmp_path, "grey", baseColor={"linear": [0.5, 0.5, 0.5]}, reflectance=0.0, roughness=1.0)
    result = render(tmp_path, [m], env="white", env_scale=0.0, sun=(0.0, 0.0, 1.0), sun_lux=1000.0)
    rgb = center(result.image.radiance)
    luminance = float(rgb @ np.array([0.2126, 0.7152, 0.0722]))  # BT.709 luminance weights
    n = pixel_normal(CELL // 2, CELL // 2)
    e_spec = reference_dfg(min(n[2], TABLE_NOV_MAX), 1.0, "x")  # f0 = 0: E = x
    expected = 0.5 / math.pi * 1000.0 * n[2] * (1 - e_spec)
    assert luminance == pytest.approx(expected, rel=DFG_TABLE + 2e-3)


def test_the_sun_of_illuminant_a_has_its_published_chromaticity():
    """A Planckian radiator at 2856 K is CIE illuminant A, x, y = 0.44757, 0.40745 (CIE 15:2004):
    the sun's linear Rec.709 colour, taken to XYZ with the BT.709 matrix, lands there."""
    from pbrtool.render.sun import sun_color

    rgb_to_xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = rgb_to_xyz @ sun_color(2856.0)
    assert xyz[1] == pytest.approx(1.0, abs=1e-3)  # unit luminance
    assert xyz[0] / xyz.sum() == pytest.approx(0.44757, abs=2e-3)
    assert xyz[1] / xyz.sum() == pytest.approx(0.40745, abs=2e-3)


def test_the_sun_colours_the_render(tmp_path):
    """A white Lambertian under a 2000 K sun is red, under a 20000 K sun blue."""
    m = material(tmp_path, "white", baseColor={"linear": [0.8, 0.8, 0.8]}, roughness=1.0)
    warm = center(render(tmp_path, [m], env="white", env_scale=0.0, sun=(0, 0, 1), sun_kelvin=2000.0).image.radiance)
    cool = center(render(tmp_path, [m], env="white", env_scale=0.0, sun=(0, 0, 1), sun_kelvin=20000.0).image.radiance)
    assert warm[0] > 2 * warm[2] and cool[2] > 1.2 * cool[0]


# exposure and tone curve -----------------------------------------------------------------------

def narkowicz(x):
    """ACES filmic fit of Narkowicz (2015)."""
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def srgb_encode(v):
    """IEC 61966-2-1 transfer function."""
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * np.power(v, 1 / 2.4) - 0.055)


@pytest.mark.parametrize("x", [0.0, 0.05, 0.18, 0.5, 1.0, 3.0, 20.0])
def test_aces_filmic_is_narkowiczs_fit(x):
    assert float(aces_filmic(np.array([x]))[0]) == pytest.approx(float(narkowicz(x)), abs=1e-6)
    assert aces_filmic(np.array([x], np.float64)).dtype == np.float32  # "float32 is enough here": half the memory


def test_exposure_and_ev100_follow_filaments_camera():
    """EV100 = log2(N^2 / t * 100 / S), exposure = 1 / (1.2 * 2^EV100) (Filament.md)."""
    assert ev100_from_camera(16.0, 1 / 125, 100.0) == pytest.approx(math.log2(256 * 125))
    assert ev100_from_camera(2.8, 1 / 60, 400.0) == pytest.approx(math.log2(2.8**2 * 60 * 100 / 400))
    assert exposure_from_ev100(0.0) == pytest.approx(1 / 1.2)
    assert exposure_from_ev100(15.0) == pytest.approx(1 / (1.2 * 2**15))


@pytest.mark.parametrize("block_pixels", [1 << 18, 7])
def test_srgb8_is_the_exposed_tone_curve_encoded_and_rounded(block_pixels):
    rng = np.random.default_rng(31)
    linear = rng.uniform(0, 30, (9, 5, 3)).astype(np.float32)
    linear[0, 0] = [0.0, 1e-4, 1e4]
    alpha = rng.uniform(-0.5, 1.5, (9, 5))
    out = to_srgb8(linear, 0.25, alpha, block_pixels=block_pixels)
    expected = np.round(np.clip(srgb_encode(narkowicz(0.25 * linear.astype(np.float64))), 0, 1) * 255)
    assert out.dtype == np.uint8 and out.shape == (9, 5, 4)
    assert np.abs(out[..., :3].astype(int) - expected).max() <= 1  # float32 tone curve: a rounding step at most
    assert np.array_equal(out[..., 3], np.round(np.clip(alpha, 0, 1) * 255))
    assert to_srgb8(linear, 0.25).shape == (9, 5, 3)
    # every block is written: the picture upside down is the same rows upside down (a block left
    # out would hold whatever the memory held, often the previous picture's rows)
    flipped = to_srgb8(linear[::-1].copy(), 0.25, alpha[::-1].copy(), block_pixels=block_pixels)
    assert np.array_equal(flipped, out[::-1])


def test_the_meter_averages_over_the_whole_visible_disk():
    """W(n) = 1000 (1 + n_x + n_y^2): over the disk seen from +Z, n_x averages 0 and n_y^2 1/4
    (the integral of y^2 over the unit disk, pi/4, over its area), so with the highlight cap out of
    the way EV100 = log2(pi 1250 100 / 250)."""
    ev = metered_ev100(lambda n: 1000 * (1 + n[:, 0] + n[:, 1] ** 2), highlight=1e9)
    assert ev == pytest.approx(math.log2(math.pi * 1250 * 100 / 250), abs=0.01)


def test_a_float32_light_is_metered_in_float64():
    """The mean of float32 luminances taken in float64: the EV of the same numbers, to 1e-12."""
    seen = []

    def white(n):
        seen.append(n)
        return (1000 * (1.5 + 0.3 * n[:, 0] + 0.7 * n[:, 1] ** 2) + 0.001 * n[:, 2]).astype(np.float32)

    ev = metered_ev100(white, highlight=1e9)
    values = white(seen[0]).astype(np.float64)
    assert ev == pytest.approx(math.log2(math.pi * values.mean() * 100 / 250), abs=1e-12)


def test_metering_reads_the_light_as_an_incident_meter_and_caps_the_highlight():
    """A uniform white sphere of luminance W everywhere: E = pi W, EV100 = log2(pi W 100 / 250), unless
    1 / (1.2 2^EV100) W exceeds the highlight 4, then EV100 = log2(W / (1.2 4))."""
    for w in (1.0, 1e3):
        ev = metered_ev100(lambda n, w=w: np.full(len(n), w))
        assert ev == pytest.approx(max(math.log2(math.pi * w * 100 / 250), math.log2(w / 4.8)))
    # a sun from +Z: W = E n.z / pi, whose mean over the disk is E (2/3) / pi
    ev = metered_ev100(lambda n: 1e5 * np.maximum(n[:, 2], 0) / np.pi)
    assert ev == pytest.approx(math.log2(1e5 * 2 / 3 * 100 / 250), abs=0.01)
    # a small bright spot: the meter reads little, the highlight sets the exposure
    assert metered_ev100(lambda n: np.where(n[:, 2] > 0.99, 1e4, 0.0)) == pytest.approx(math.log2(1e4 / 4.8))
    assert metered_ev100(lambda n: np.zeros(len(n))) == 0.0
    assert metered_ev100(lambda n: np.full(len(n), np.nan)) == 0.0


@pytest.mark.slow
def test_the_png_holds_the_exposed_tone_mapped_radiance(tmp_path):
    """The background of a uniform environment of 3 nits at EV100 2: sRGB(ACES(3 / (1.2 * 4)))."""
    m = material(tmp_path, "grey", baseColor=[0.5, 0.5, 0.5])
    args = [PBRTOOL, "preview", m, "--env", "white", "--env-scale", "3", "--ev100", "2", "--size", "32", "-o", "p.exr"]
    assert subprocess.run([str(a) for a in args], cwd=tmp_path, capture_output=True).returncode == 0
    import OpenImageIO as oiio  # noqa: PLC0415 - reading the output back

    png = np.asarray(oiio.ImageBuf(str(tmp_path / "p.png")).get_pixels(oiio.UINT8))
    expected = np.round(srgb_encode(narkowicz(3.0 / (1.2 * 4.0))) * 255)
    assert np.all(np.abs(png[0, 0].astype(int) - int(expected)) <= 1)


@pytest.mark.slow
def test_camera_settings_give_the_exposure_on_the_command_line(tmp_path):
    m = material(tmp_path, "grey", baseColor=[0.5, 0.5, 0.5])
    args = [PBRTOOL, "preview", m, "--env", "white", "--aperture", "16", "--shutter", "0.008", "--iso", "100",
            "--size", "16", "-o", "c.exr"]
    out = subprocess.run([str(a) for a in args], cwd=tmp_path, capture_output=True, text=True).stdout
    assert f"EV100 {math.log2(256 / 0.008):.2f}" in out


# clear coat, anisotropy, furnace ---------------------------------------------------------------

def test_clear_coat_attenuates_the_base_by_one_minus_fc(tmp_path):
    """In a uniform environment of radiance 1: with a coat, base (1 - Fc) + Fc, Fc the Schlick
    Fresnel of f0 0.04 at NoV (Filament.md 'Clear coat')."""
    plain = material(tmp_path, "plain", baseColor={"linear": [0.5, 0.5, 0.5]}, roughness=0.8)
    coated = material(tmp_path, "coated", baseColor={"linear": [0.5, 0.5, 0.5]}, roughness=0.8, clearCoat=1.0,
                      clearCoatRoughness=1.0)
    image = render(tmp_path, [plain, coated], env="white").image.radiance
    for i, j in ((CELL // 2, CELL // 2), (10, CELL // 2), (CELL // 2, 6)):
        nov = pixel_normal(i, j)[2]
        fc = 0.04 + 0.96 * (1 - nov) ** 5
        base, with_coat = image[j, i], image[j, CELL + i]
        assert with_coat == pytest.approx(base * (1 - fc) + fc, rel=1e-4)


def highlight_spread(image: np.ndarray) -> tuple[float, float]:
    """Second moments (x, y) of the brightest part of a cell."""
    y = image[..., 1]
    weights = np.where(y > 0.25 * y.max(), y, 0.0)
    rows, columns = np.indices(weights.shape)
    cx, cy = (weights * columns).sum() / weights.sum(), (weights * rows).sum() / weights.sum()
    return (float((weights * (columns - cx) ** 2).sum() / weights.sum()),
            float((weights * (rows - cy) ** 2).sum() / weights.sum()))


def test_anisotropy_stretches_the_highlight_along_the_tangent(tmp_path):
    """at = alpha (1 + a) > ab for a > 0: the lobe is wider along the tangent (+x at the sphere's
    center), so a sun's highlight is longer in x; a < 0 turns it; a = 0 is isotropic."""
    common = dict(baseColor=[0.9, 0.9, 0.9], metallic=1.0, roughness=0.35)
    files = [material(tmp_path, "x", anisotropy=0.8, **common), material(tmp_path, "y", anisotropy=-0.8, **common),
             material(tmp_path, "iso", **common), material(tmp_path, "zero", anisotropy=0.0, **common)]
    result = render(tmp_path, files, env="white", env_scale=0.0, sun=(0, 0, 1), sun_lux=1000.0)
    image, columns = result.image.radiance, result.columns
    cells = [image[(k // columns) * CELL : (k // columns + 1) * CELL, (k % columns) * CELL : (k % columns + 1) * CELL]
             for k in range(4)]
    sx, sy = highlight_spread(cells[0])
    assert sx > 2 * sy
    tx, ty = highlight_spread(cells[1])
    assert ty > 2 * tx
    assert np.allclose(cells[2], cells[3])


@pytest.mark.slow
def test_furnace_at_f0_one_half(tmp_path):
    """A metal of f0 = 0.5 in a uniform environment of radiance 1 shows E EC, with
    E = x + f0 (y - x) and EC = 1 + f0 (1/y - 1) from the independent DFG reference, read as
    Filament's engine shows its built-in 128 x 128 table: two rows (2/128 of roughness) rougher."""
    m = material(tmp_path, "half", baseColor={"linear": [0.5, 0.5, 0.5]}, metallic=1.0, roughness=0.5)
    image = render(tmp_path, [m], env="white", specular_aa=False).image.radiance
    engine_roughness = 0.5 + 2 / 128
    for i, j in ((CELL // 2, CELL // 2), (12, CELL // 2), (CELL // 2, 50)):
        nov = min(pixel_normal(i, j)[2], TABLE_NOV_MAX)
        x, y = reference_dfg(nov, engine_roughness, "x"), reference_dfg(nov, engine_roughness, "y")
        expected = (x + 0.5 * (y - x)) * (1 + 0.5 * (1 / y - 1))
        assert image[j, i] == pytest.approx([expected] * 3, rel=DFG_TABLE)


@pytest.mark.slow
def test_compares_reference_is_lit_by_the_ibl_file(tmp_path):
    """--ibl FILE --compare: both halves see the file's light; a white prefiltered file makes the
    reference's background 1 and a white Lambertian nearly 1, not the studio preset."""
    env = subprocess.run([PBRTOOL, "env", "white", "--width", "64", "-o", "w.exr"], cwd=tmp_path, capture_output=True)
    pre = subprocess.run([PBRTOOL, "prefilter", "w.exr", "--size", "16", "-o", "w_ibl.exr", "-q"], cwd=tmp_path,
                         capture_output=True)
    assert env.returncode == pre.returncode == 0
    m = material(tmp_path, "white", baseColor={"linear": [1.0, 1.0, 1.0]}, roughness=1.0)
    result = render(tmp_path, [m], ibl=tmp_path / "w_ibl.exr", compare=True, spp=16)
    reference = result.images["reference"].radiance
    mask = result.images["reference"].sphere_mask
    assert np.allclose(reference[~mask], 1.0, atol=1e-3)
    assert 0.9 < float(reference[mask].mean()) < 1.05


def test_burley_diffuse_closed_form():
    """Fd = (1/pi) (1 + (F90 - 1)(1 - NoL)^5)(1 + (F90 - 1)(1 - NoV)^5), F90 = 0.5 + 2 alpha LoH^2."""
    for nov, nol, loh, alpha in ((1.0, 1.0, 1.0, 0.3), (0.5, 0.8, 0.9, 1.0), (0.1, 0.2, 0.6, 0.05)):
        f90 = 0.5 + 2 * alpha * loh * loh
        expected = (1 + (f90 - 1) * (1 - nol) ** 5) * (1 + (f90 - 1) * (1 - nov) ** 5) / math.pi
        assert float(fd_burley(nov, nol, loh, alpha)) == pytest.approx(expected, rel=1e-12)


def test_burley_in_the_render_differs_from_lambert_as_the_formula_says(tmp_path):
    """At the sphere's center under a sun from the camera (NoV = NoL = LoH = 1) Burley equals
    Lambert; towards the rim, where NoL = NoV is small, F90 < 1 darkens it by the ratio above."""
    m = material(tmp_path, "rough", baseColor={"linear": [0.5, 0.5, 0.5]}, roughness=0.2, reflectance=0.0)
    kwargs = dict(env="white", env_scale=0.0, sun=(0.0, 0.0, 1.0), sun_lux=1000.0)
    lambert = render(tmp_path, [m], **kwargs).image.radiance
    burley = render(tmp_path, [m], diffuse="burley", **kwargs).image.radiance
    c = (CELL // 2, CELL // 2)
    assert burley[c] == pytest.approx(lambert[c], rel=1e-3)  # F90 = 0.5 + 2 alpha, (1 - 1)^5 = 0
    i, j = 3, CELL // 2
    n = pixel_normal(i, j)
    f90 = 0.5 + 2 * 0.04  # l = v: h = v, LoH = 1; alpha = 0.2^2
    ratio = (1 + (f90 - 1) * (1 - n[2]) ** 5) ** 2
    rim_l, rim_b = lambert[j, i], burley[j, i]
    assert rim_b == pytest.approx(rim_l * ratio, rel=5e-3)


def test_rays_hit_the_unit_sphere_at_the_nearest_positive_root():
    """|o + t d| = 1: from (0, 0, 1.5) straight down -z, t = 0.5 at (0, 0, 1); from (0, 0, 3) at an
    angle, the closed form t = -b - sqrt(b^2 - c); a ray that starts past the sphere or misses it has
    no hit."""
    from pbrtool.render.camera import intersect_unit_sphere

    origins = np.array([[0.0, 0.0, 1.5], [0.0, 0.0, 3.0], [0.0, 0.0, -1.5], [0.0, 2.0, 3.0]])
    d = np.array([[0.0, 0.0, -1.0], [0.2, 0.1, -1.0], [0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = intersect_unit_sphere(origins, d)
    assert hits.mask.tolist() == [True, True, False, False]
    b = origins[1] @ d[1]
    t = -b - math.sqrt(b * b - (origins[1] @ origins[1] - 1))
    assert np.allclose(hits.normal, [[0.0, 0.0, 1.0], origins[1] + t * d[1]], atol=1e-12)
    assert np.allclose(hits.view, -d[:2], atol=1e-15)
