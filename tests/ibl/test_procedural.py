"""The built-in environments against the README's description ("Built-in environments"), at texels
placed on a half-degree grid: a 721 x 361 map has a texel at every half degree of elevation and azimuth."""

import numpy as np
import pytest

from pbrtool.ibl import procedural
from tests.common import latlong_directions, latlong_solid_angles

W, H = 721, 361


def texel(elevation, azimuth):
    """Row and column of the texel at (elevation, azimuth) in degrees of a W x H map (OpenEXR's lat-long:
    row 0 at +90, column 0 at azimuth +180, azimuth decreasing to the right)."""
    row, column = (90 - elevation) * (H - 1) / 180, (180 - azimuth) * (W - 1) / 360
    assert row == int(row) and column == int(column)
    return int(row), int(column)


def unit(elevation, azimuth):
    e, a = np.radians(elevation), np.radians(azimuth)
    return np.array([np.sin(a) * np.cos(e), np.sin(e), np.cos(a) * np.cos(e)])


@pytest.fixture(scope="module")
def sky():
    return procedural.sky_with_sun(W, H)


@pytest.fixture(scope="module")
def studio():
    return procedural.studio(W, H)


def test_preset_shapes_and_defaults():
    assert procedural.sky_with_sun(64).shape == (32, 64, 3) and procedural.sky_with_sun(64).dtype == np.float32
    assert procedural.sky_with_sun().shape == (256, 512, 3)
    assert procedural.studio(64).shape == (32, 64, 3) and procedural.studio().shape == (512, 1024, 3)
    assert procedural.studio(64).dtype == np.float32
    white = procedural.uniform(8, 4)
    assert white.shape == (4, 8, 3) and white.dtype == np.float32 and (white == 1).all()
    assert (procedural.uniform(8, 4, (0.5, 2.0, 3.0)) == [0.5, 2.0, 3.0]).all()
    assert {name: preset(16).shape for name, preset in procedural.PRESETS.items()} == {
        "studio": (8, 16, 3), "sky": (8, 16, 3), "white": (8, 16, 3)}
    assert procedural.PRESETS["sky"](16).tobytes() == procedural.sky_with_sun(16).tobytes()
    assert procedural.PRESETS["studio"](16).tobytes() == procedural.studio(16).tobytes()


def test_directions_from_angles():
    assert np.allclose(procedural.direction_from_angles(90, 0), [0, 1, 0])
    assert np.allclose(procedural.direction_from_angles(0, 90), [1, 0, 0])
    assert np.allclose(procedural.direction_from_angles(30, 40), unit(30, 40))


@pytest.mark.parametrize("elevation", [90.0, 45.0, 10.0, 0.0])
def test_the_sky_is_linear_in_height(sky, elevation):
    y = np.sin(np.radians(elevation))
    zenith, horizon = np.array([0.6, 0.8, 1.2]), np.array([1.1, 1.2, 1.3])
    expected = horizon + (zenith - horizon) * y
    assert np.allclose(sky[texel(elevation, -120.0)], expected, rtol=1e-6)


@pytest.mark.parametrize("elevation, azimuth, light", [(-3.5, 7.5, True), (-3.5, 22.5, False), (-10.0, 7.5, False),
                                                       (-10.0, -7.5, True), (-80.0, 100.0, True), (-0.5, -170.0, True)])
def test_the_ground_is_checked_and_striped(sky, elevation, azimuth, light):
    """Checks of 15 x 7.5 degrees: (floor(azimuth / 15) + floor(elevation / 7.5)) odd is light."""
    assert (int(np.floor(azimuth / 15) + np.floor(elevation / 7.5)) % 2 == 1) is light
    base = np.array([0.30, 0.22, 0.13]) if light else np.array([0.15, 0.12, 0.08])
    base[0] += 0.05 * (1 + np.sin(np.radians(40 * azimuth))) / 2
    assert np.allclose(sky[texel(elevation, azimuth)], base, rtol=1e-6)


def test_the_sun_is_a_disk_one_and_a_half_degrees_across(sky):
    sun = 5e4 * np.array([1.0, 0.95, 0.85])
    assert np.allclose(sky[texel(30.0, 40.0)], sun, rtol=1e-6)
    # 0.5 degrees of elevation or azimuth (0.43 degrees of arc) inside; 1 degree of either outside
    for elevation, azimuth, inside in [(30.5, 40.0, True), (29.5, 40.0, True), (30.0, 40.5, True), (31.0, 40.0, False),
                                       (30.0, 41.0, False), (29.0, 40.0, False)]:
        assert bool(sky[texel(elevation, azimuth)][0] == sun[0]) is inside
    d = latlong_directions(W, H)
    disk = d @ unit(30, 40) >= np.cos(np.radians(0.75))
    assert np.array_equal(sky[..., 0] == np.float32(5e4), disk)


def test_a_coarse_sky_puts_the_suns_power_in_the_nearest_texel():
    """40 x 20 texels (9.5 degrees of elevation apart): the disk falls between texel centers, so the
    nearest texel carries its power, 5e4 x 2 pi (1 - cos 0.75 degrees) (1, 0.95, 0.85), over its own
    solid angle."""
    w, h = 40, 20
    image = procedural.sky_with_sun(w, h)
    d = latlong_directions(w, h)
    row, column = np.unravel_index(np.argmax(d @ unit(30, 40)), (h, w))
    omega = latlong_solid_angles(w, h)[row, column]
    power = 5e4 * 2 * np.pi * (1 - np.cos(np.radians(0.75))) * np.array([1.0, 0.95, 0.85])
    assert np.allclose(image[row, column] * omega, power, rtol=1e-5)
    assert (image.max(axis=-1) < 10).sum() == w * h - 1  # the rest is sky and ground


@pytest.mark.parametrize("elevation, azimuth, expected", [
    (90.0, 0.0, [0.28, 0.28, 0.28 * 1.02]),  # wall at the zenith
    (45.0, 135.0, [0.18 + 0.1 * np.sin(np.radians(45))] * 2 + [(0.18 + 0.1 * np.sin(np.radians(45))) * 1.02]),
    (-2.0, 135.0, [0.18, 0.18, 0.18 * 1.02]),  # y = -0.035: still wall
    (-3.0, 135.0, [0.25, 0.24, 0.22]),  # y = -0.052: floor
    (-60.0, 0.0, [0.25, 0.24, 0.22]),
    (35.0, -40.0, [12.0, 12.0, 11.5]),  # key
    (15.0, 70.0, [4.0, 4.1, 4.3]),  # fill
    (20.0, 180.0, [8.0, 8.0, 8.0]),  # rim
    (50.0, 10.0, [400.0, 390.0, 370.0]),  # hot
    (51.5, 10.0, [400.0, 390.0, 370.0]),  # 1.5 degrees off: inside its 2 degree radius
    (52.5, 10.0, [0.18 + 0.1 * np.sin(np.radians(52.5))] * 2 + [(0.18 + 0.1 * np.sin(np.radians(52.5))) * 1.02]),
])
def test_the_studio_holds_its_walls_floor_and_lights(studio, elevation, azimuth, expected):
    assert np.allclose(studio[texel(elevation, azimuth)], expected, rtol=1e-6)


def _box_direction(center, across_deg, up_deg):
    """The direction seen at angles (across, up) from a box's center, in the box's own frame:
    right = +Y x center, up = center x right."""
    c = center / np.linalg.norm(center)
    right = np.cross([0.0, 1.0, 0.0], c)
    right /= np.linalg.norm(right)
    up = np.cross(c, right)
    d = c + np.tan(np.radians(across_deg)) * right + np.tan(np.radians(up_deg)) * up
    return d / np.linalg.norm(d)


@pytest.mark.parametrize("name, elevation, azimuth, across, up, value", [
    ("key", 35.0, -40.0, 22.0, 16.0, [12.0, 12.0, 11.5]),
    ("fill", 15.0, 70.0, 14.0, 20.0, [4.0, 4.1, 4.3]),
    ("rim", 20.0, 180.0, 30.0, 3.0, [8.0, 8.0, 8.0]),
])
def test_softboxes_reach_their_half_angles_and_no_further(studio, name, elevation, azimuth, across, up, value):
    center = unit(elevation, azimuth)
    inside = [_box_direction(center, s * 0.97 * across, t * 0.97 * up) for s in (-1, 1) for t in (-1, 1)]
    outside = [_box_direction(center, s * 1.03 * across, 0) for s in (-1, 1)]
    outside += [_box_direction(center, 0, t * 1.03 * up) for t in (-1, 1)]
    mask = procedural._softbox(np.array(inside + outside + [-center]), center, across, up)
    assert mask.tolist() == [True] * 4 + [False] * 5, name
    # and the studio map is lit there: the texel nearest the box's center holds its radiance
    assert np.allclose(studio[texel(elevation, azimuth)], value), name


# The README's description as formulas, for whole maps. Texels within 1e-9 of an edge between two
# parts (a check's border, the sun's rim, a box's side) may fall either way and are left out.
EDGE = 1e-9


def sky_spec(d):
    """[..., 3] radiance of the sky preset and a mask of the texels it decides (not on an edge)."""
    y = d[..., 1]
    azimuth, elevation = np.degrees(np.arctan2(d[..., 0], d[..., 2])), np.degrees(np.arcsin(np.clip(y, -1, 1)))
    zenith, horizon = np.array([0.6, 0.8, 1.2]), np.array([1.1, 1.2, 1.3])
    light = (np.floor(azimuth / 15) + np.floor(elevation / 7.5)) % 2 == 1
    ground = np.where(light[..., None], [0.30, 0.22, 0.13], [0.15, 0.12, 0.08])
    ground[..., 0] += 0.05 * (1 + np.sin(np.radians(40 * azimuth))) / 2
    out = np.where((y >= 0)[..., None], horizon + (zenith - horizon) * y[..., None], ground)
    cosine = d @ unit(30, 40)
    out[cosine >= np.cos(np.radians(0.75))] = 5e4 * np.array([1.0, 0.95, 0.85])
    decided = (np.abs(cosine - np.cos(np.radians(0.75))) > EDGE) & (np.abs(y) > EDGE)
    for angle, period in ((azimuth, 15), (elevation, 7.5)):
        decided &= np.abs(angle / period - np.round(angle / period)) > EDGE
    return out, decided


def _box(d, elevation, azimuth, across, up):
    c = unit(elevation, azimuth)
    right = np.cross([0.0, 1.0, 0.0], c)
    right /= np.linalg.norm(right)
    top = np.cross(c, right)
    forward = d @ c
    x, y = (d @ right) / np.where(forward > 0, forward, 1), (d @ top) / np.where(forward > 0, forward, 1)
    tx, ty = np.tan(np.radians(across)), np.tan(np.radians(up))
    inside = (forward > 0) & (np.abs(x) <= tx) & (np.abs(y) <= ty)
    edge = (forward > 0) & ((np.abs(np.abs(x) - tx) < EDGE) | (np.abs(np.abs(y) - ty) < EDGE))
    return inside, edge


def studio_spec(d):
    y = d[..., 1]
    wall = 0.18 + 0.1 * np.clip(y, 0, 1)
    out = np.stack([wall, wall, wall * 1.02], -1)
    out[y < -0.05] = [0.25, 0.24, 0.22]
    decided = np.abs(y + 0.05) > EDGE
    for box, value in (((35, -40, 22, 16), [12.0, 12.0, 11.5]), ((15, 70, 14, 20), [4.0, 4.1, 4.3]),
                       ((20, 180, 30, 3), [8.0, 8.0, 8.0])):
        inside, edge = _box(d, *box)
        out[inside] = value
        decided &= ~edge
    cosine = d @ unit(50, 10)
    out[cosine >= np.cos(np.radians(2.0))] = [400.0, 390.0, 370.0]
    decided &= np.abs(cosine - np.cos(np.radians(2.0))) > EDGE
    return out, decided


@pytest.mark.parametrize("name", ["sky", "studio"])
def test_every_texel_of_a_preset_is_as_described(sky, studio, name):
    image = sky if name == "sky" else studio
    expected, decided = (sky_spec if name == "sky" else studio_spec)(latlong_directions(W, H))
    assert decided.mean() > 0.85  # on the half-degree grid every 15th row and 30th column sits on a check's edge
    assert np.allclose(image[decided], expected[decided], rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sky", "studio"])
def test_a_map_taller_than_two_chunks_of_rows_is_whole(name):
    """2048 x 1100: rows are made 512 at a time (2^20 texels), so the last rows come from a third chunk."""
    image = procedural.sky_with_sun(2048, 1100) if name == "sky" else procedural.studio(2048, 1100)
    expected, decided = (sky_spec if name == "sky" else studio_spec)(latlong_directions(2048, 1100))
    assert np.allclose(image[decided], expected[decided], rtol=1e-6)
