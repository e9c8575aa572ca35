"""Prefiltering against brute force (a sum over every source texel with its solid angle)."""

import numpy as np
import pytest
from scipy import integrate

from pbrtool.ibl import convolution, envmap, prefilter, procedural
from pbrtool.ibl.brute_force import prefiltered_reference
from pbrtool.ibl.convolution import ClusterPyramid
from pbrtool.ibl.environment import Environment, resample_to_cube, split_bright
from pbrtool.ibl.irradiance import sh_irradiance
from pbrtool.jobs.prefilter import read_source
from pbrtool.shading.brdf import d_ggx
from tests.common import DATA, latlong_directions, texels_in_chunks, unit_vectors
from tests.tolerances import PREFILTER_GOALS

LEVELS = 5


def test_level_roughness_inverts_filaments_lod():
    r = prefilter.level_roughness(LEVELS)
    assert r[0] == 0 and r[-1] == 1
    assert np.allclose((LEVELS - 1) * r * (2 - r), np.arange(LEVELS))


@pytest.mark.parametrize("alpha", [0.0005, 0.018, 0.25, 1.0])
def test_lobe_normalization_matches_scipy(alpha):
    """int K dl = 2 pi int_0^1 D(sqrt((1+mu)/2)) mu dmu over mu = cos(gamma)."""
    def integrand(mu):
        c2 = 0.5 * (1 + mu)
        a2 = alpha * alpha
        return 2 * np.pi * a2 / (np.pi * (c2 * (a2 - 1) + 1) ** 2) * mu
    reference, _ = integrate.quad(integrand, 0, 1, points=[1 - 4 * alpha**2, 1 - alpha**2] if alpha < 0.5 else None,
                                  epsabs=1e-13, epsrel=1e-12, limit=500)
    assert prefilter.lobe_normalization(alpha) == pytest.approx(reference, rel=1e-9)


@pytest.mark.parametrize("layout", ["cube", "latlong"])
def test_constant_environment_stays_constant(layout):
    env = Environment("latlong", procedural.uniform(64, 32, (0.5, 1.0, 2.0)))
    out = prefilter.prefilter_levels(env, 16, LEVELS, layout=layout)
    for level in out.levels:
        assert np.allclose(level, [0.5, 1.0, 2.0], rtol=1e-6, atol=0)


def ggx_kernel(cos_gamma, alpha):
    """K = D(h) <d.l> with n = v = d, from d_ggx (Walter et al. 2007), not from the prefilter."""
    cos_h = np.sqrt(np.clip(0.5 * (1 + cos_gamma), 0, 1))
    return d_ggx(cos_h, alpha) * np.maximum(cos_gamma, 0)


def test_one_bright_texel_gives_the_ggx_lobe():
    """A single bright texel over black: P(d) = L w K(d . l) / sum_j w_j K(d . l_j), the lobe of
    the texel's direction l normalized as the texel sum normalizes it."""
    image = np.zeros((32, 64, 3), np.float32)
    image[10, 20] = 1e4
    env = Environment("latlong", image)
    light = envmap.latlong_directions(64, 32)[10, 20]
    omega = envmap.latlong_solid_angles(64, 32)
    texels = envmap.latlong_directions(64, 32).reshape(-1, 3)
    out = prefilter.prefilter_levels(env, 16, LEVELS)
    d = envmap.cube_directions(16 >> 2).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    alpha = out.roughness[2] ** 2
    expected = 1e4 * omega[10, 20] * ggx_kernel(d @ light, alpha) / (ggx_kernel(d @ texels.T, alpha) @ omega.ravel())
    value = out.levels[2].reshape(-1, 3)[:, 0]
    lit = expected > 1e-3 * expected.max()
    assert np.allclose(value[lit], expected[lit], rtol=2e-3)
    assert np.all(value[expected == 0] == 0)


def sky_environment(width=256):
    return Environment("latlong", procedural.sky_with_sun(width))


def level_errors(env, face, quality, directions):
    """Relative errors (max over RGB / max reference channel) at the directions, per level 1..L-1,
    of the prefilter's values there (computed as for the level's texels)."""
    pyramid = ClusterPyramid.build(env)
    errors = {}
    for k, r in enumerate(prefilter.level_roughness(LEVELS)[1:], start=1):
        reference = prefiltered_reference(directions, env, r * r)
        spacing = prefilter.level_spacing("cube", face >> k)
        value = prefilter.prefilter_directions(directions, r * r, pyramid, prefilter.PrefilterQuality(quality),
                                               spacing)
        errors[k] = np.abs(value - reference).max(axis=1) / reference.max(axis=1)
    return errors


@pytest.fixture(scope="module")
def sky_errors():
    return level_errors(sky_environment(), 128, "default", unit_vectors(300))


@pytest.mark.slow
@pytest.mark.parametrize("level", range(1, LEVELS))
def test_sky_with_sun_meets_the_accuracy_goal(sky_errors, level):
    """Goal: median <= 0.5 %, 90th percentile <= 2 % at every level (the real maps: test_real_maps.py)."""
    errors = sky_errors[level]
    median_goal, p90_goal = PREFILTER_GOALS["default"]
    assert np.median(errors) <= median_goal
    assert np.percentile(errors, 90) <= p90_goal


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["studio", "sky"])
@pytest.mark.parametrize("quality, goal", list(PREFILTER_GOALS.items()))
def test_presets_meet_the_accuracy_goals(preset, quality, goal):
    env = Environment("latlong", procedural.PRESETS[preset](256))
    for k, errors in level_errors(env, 64, quality, unit_vectors(200, seed=9)).items():
        assert np.median(errors) <= goal[0], (k, np.median(errors))
        assert np.percentile(errors, 90) <= goal[1], (k, np.percentile(errors, 90))


def test_higher_quality_reduces_the_error():
    env = sky_environment(128)
    d = unit_vectors(200, seed=3)
    rms = []
    for quality in ("draft", "default", "high"):
        errors = np.concatenate(list(level_errors(env, 64, quality, d).values()))
        rms.append(np.sqrt(np.mean(errors ** 2)))
    assert rms[0] > rms[1] > rms[2]


def test_sun_is_split_off_exactly():
    env = sky_environment(128)
    smooth, lights = split_bright(env)
    total = sum((omega[:, None] * radiance).sum(axis=0) for _, omega, radiance in env.texels())
    rest = sum((omega[:, None] * radiance).sum(axis=0) for _, omega, radiance in smooth.texels())
    assert lights.count > 0
    assert np.allclose(rest + lights.power.sum(axis=0), total, rtol=1e-9)


@pytest.mark.parametrize("width", [32, 512])
def test_resampling_to_cube_keeps_the_energy(width):
    """Both resampling paths (texel sums, supersampled lookups) preserve int L dw."""
    env = sky_environment(width)
    env = env.with_image(np.minimum(env.image, 10.0))  # no sun: lookups cannot see a sub-texel sun
    total = sum((omega[:, None] * radiance).sum(axis=0) for _, omega, radiance in env.texels())
    for size in (8, 64):
        cube = resample_to_cube(env, size)
        energy = (cube * envmap.cube_solid_angles(size)[None, ..., None]).sum(axis=(0, 1, 2))
        assert np.allclose(energy, total, rtol=2e-2)


def test_extremes_are_finite():
    black = Environment("latlong", np.zeros((16, 32, 3), np.float32))
    for level in prefilter.prefilter_levels(black, 8, 4).levels:
        assert np.all(level == 0)
    tiny = Environment("latlong", np.full((1, 2, 3), 3.0, np.float32))
    for level in prefilter.prefilter_levels(tiny, 4, 3).levels:
        assert np.allclose(level, 3.0)
    hdr = sky_environment(64)
    hdr = hdr.with_image(np.where(hdr.image > 100, 1e5, hdr.image).astype(np.float32))
    for level in prefilter.prefilter_levels(hdr, 16, LEVELS).levels:
        assert np.all(np.isfinite(level)) and np.all(level >= 0)


def test_rotation_moves_the_sun():
    env = sky_environment(128)
    plain = prefilter.prefilter_levels(env, 16, LEVELS).levels[2]
    turned = prefilter.prefilter_levels(Environment("latlong", env.image, rotation=90.0), 16, LEVELS).levels[2]
    d = envmap.cube_directions(4).reshape(-1, 3)
    brightest_plain = d[np.argmax(plain.reshape(-1, 3)[:, 0])]
    brightest_turned = d[np.argmax(turned.reshape(-1, 3)[:, 0])]
    assert np.allclose(envmap.rotate_y(brightest_plain, 90), brightest_turned, atol=0.5)


def test_a_texel_near_the_float32_maximum_stays_finite_and_exact():
    image = np.full((64, 128, 3), 0.5, np.float32)
    image[20, 30] = 3.4e38  # float32's largest finite values: products with kernel weights would overflow
    env = Environment("latlong", image)
    with np.errstate(over="raise", invalid="raise"):
        out = prefilter.prefilter_levels(env, 16, LEVELS)
    assert all(np.all(np.isfinite(level)) for level in out.levels)
    d = unit_vectors(50, seed=4)
    pyramid = ClusterPyramid.build(env)
    for k in (1, 4):
        alpha = prefilter.level_roughness(LEVELS)[k] ** 2
        value = prefilter.prefilter_directions(d, alpha, pyramid, prefilter.PrefilterQuality(),
                                               prefilter.level_spacing("cube", 16 >> k))
        errors = np.abs(value - prefiltered_reference(d, env, alpha)).max(axis=1) / value.max(axis=1)
        goal = PREFILTER_GOALS["default"]
        assert np.median(errors) <= goal[0] and np.percentile(errors, 90) <= goal[1]


def test_rough_levels_alone_use_coarse_clusters():
    """The finest clusters are no finer than the sharpest computed lobe can use (finest_face): for
    the roughest level alone a 512x256 map is summed over a few hundred clusters, not its 131,072 texels."""
    env = Environment("latlong", procedural.sky_with_sun(512))
    quality = prefilter.PrefilterQuality("default")
    rough = prefilter.prefilter_levels(env, 16, 5, needed={4}, quality=quality)
    sharp = prefilter.prefilter_levels(env, 16, 5, needed={1}, quality=quality)
    cap = prefilter.finest_face(env, 1.0, quality)
    assert cap < prefilter.finest_face(env, sharp.roughness[1] ** 2, quality)
    assert 0 < rough.clusters <= 6 * cap * cap < sharp.clusters <= 512 * 256


def test_bilinear_holds_the_edge_values_outside_the_image():
    image = np.arange(12.0).reshape(3, 4, 1)
    x, y = np.array([-2.0, 3.0, 7.5, 1.5]), np.array([0.0, 2.0, 1.0, 9.0])
    assert envmap.bilinear(image, x, y)[:, 0].tolist() == [0.0, 11.0, 7.0, 9.5]
    # above the first row and left of the first column: row 0, column 0
    assert envmap.bilinear(image, np.array([1.5, -1.0]), np.array([-0.7, -3.0]))[:, 0].tolist() == [1.5, 0.0]


def test_a_one_texel_cube_face_looks_along_its_axis():
    """A 1 x 1 face's only texel is at the face's center (coordinate 0, not an edge)."""
    d = envmap.cube_directions(1).reshape(6, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    axes = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    assert np.allclose(d, axes)


@pytest.mark.parametrize("width, size", [(32, 16), (64, 16)])
def test_a_coarse_source_is_resampled_smoothly_not_by_nearest_texels(width, size):
    """A source coarser than the cube is read by bilinear lookups spread over each cell, within 0.02 of
    a smooth field here; summing its few texels into cells would leave most cells empty and the rest
    at their nearest texel's value (0.07 off)."""
    f = lambda d: 1.5 + d[..., 0] + 0.5 * d[..., 1] ** 2
    env = Environment("latlong", f(envmap.latlong_directions(width, width // 2))[..., None].repeat(3, -1)
                      .astype(np.float32))
    d = envmap.cube_directions(size)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    assert np.abs(resample_to_cube(env, size)[..., 0] - f(d)).max() < 0.03


def test_gpu_layout_levels_are_the_lobe_at_gpu_texel_centers():
    """layout="gpu" (the KTX outputs) evaluates each level at OpenGL's texel centers (gpu_cube)."""
    from pbrtool.ibl.gpu_cube import face_directions

    env = Environment("latlong", procedural.sky_with_sun(128))
    result = prefilter.prefilter_levels(env, 8, 3, layout="gpu")
    for k in (1, 2):
        d = face_directions(8 >> k).reshape(-1, 3)
        expected = prefiltered_reference(d, env, result.roughness[k] ** 2)
        error = np.abs(result.levels[k].reshape(-1, 3) - expected).max(axis=-1) / expected.max(axis=-1)
        assert np.median(error) < 0.01, k


def test_light_bands_may_use_coarser_clusters_and_heavy_ones_may_not():
    """_coarsening: a band carrying little of the lobe's mass may use clusters up to COARSER times
    coarser; one carrying a large share (SHARE or more) uses the finest clusters its distance allows."""
    from pbrtool.ibl.convolution import COARSER, SHARE, _coarsening

    masses = [1e-9, 1e-4, 1e-2, SHARE, 0.5, 1.0]
    factors = [_coarsening(m) for m in masses]
    assert factors == sorted(factors, reverse=True) and factors[0] == COARSER and factors[-1] == factors[-3] == 1.0


@pytest.mark.parametrize("chunk_rows", [None, 37])  # one chunk of texels, or several
def test_one_or_two_workers_prefilter_the_same_bytes(monkeypatch, chunk_rows):
    """The convolutions' tiles summed by 2 forked workers (every band, however few its tiles), the
    finest clusters' texel chunks summed by them and level 0 computed by one of them, or everything
    in this process: the same levels to the byte, on a captured map (KernerEnvLatLong)."""
    environment, _ = read_source(DATA / "KernerEnvLatLong.exr")
    if chunk_rows:  # and the texels summed in pieces by the workers, as for a large map
        texels_in_chunks(monkeypatch, environment.image.shape[1] * chunk_rows)
        assert len(environment.row_chunks()) > 2
        monkeypatch.setattr(prefilter, "PARALLEL_TEXELS", 0)
    monkeypatch.setattr(convolution, "PARALLEL_MIN_TILES", 1)
    calls = {1: [], 2: []}
    one = prefilter.prefilter_levels(environment, 16, 5, layout="gpu", jobs=1, progress=calls[1].append, sh=True)
    two = prefilter.prefilter_levels(environment, 16, 5, layout="gpu", jobs=2, progress=calls[2].append, sh=True)
    assert all(a.tobytes() == b.tobytes() for a, b in zip(one.levels, two.levels, strict=True))
    assert calls[1] == calls[2] == [1] * 5  # one report a level, either way
    # the SH, projected by a worker meanwhile or here at the end: those of every source texel
    assert one.sh.tobytes() == two.sh.tobytes() == sh_irradiance(environment).tobytes()
    assert prefilter.prefilter_levels(environment, 16, 5, layout="gpu", jobs=2).sh is None  # not asked for


def test_with_two_jobs_level_zero_and_the_sh_are_made_beside_the_clusters(monkeypatch):
    """A map up to PARALLEL_TEXELS: level 0 and the SH on another thread while this one builds
    the clusters (the planning thread never makes them); a map over it: by the forked workers,
    level 0's pieces and the finest clusters' texel chunks too (this process sums none)."""
    import multiprocessing
    import os
    import threading

    from pbrtool.ibl import gpu_cube
    from pbrtool.workers import shared_zeros

    environment, _ = read_source(DATA / "StageEnvLatLong.exr")
    made = []
    for name in ("_level_zero", "sh_irradiance"):
        real = getattr(prefilter, name)
        monkeypatch.setattr(prefilter, name, lambda *a, real=real, name=name, **k: made.append(
            (name, threading.current_thread() is threading.main_thread())) or real(*a, **k))
    prefilter.prefilter_levels(environment, 8, 4, layout="gpu", jobs=2, sh=True)
    assert sorted(made) == [("_level_zero", False), ("sh_irradiance", False)]

    texels_in_chunks(monkeypatch, environment.image.shape[1] * 16)
    monkeypatch.setattr(prefilter, "PARALLEL_TEXELS", 0)
    where = shared_zeros((2, 2), np.int64)  # pieces made [level 0, clusters] x [by this process, by others]
    counting = multiprocessing.get_context("fork").Lock()  # the pool's workers add to the same cells
    for index, (modules, name) in enumerate((((prefilter, gpu_cube), "area_part"), ((convolution,), "_texel_weights"))):
        real = getattr(modules[0], name)

        def noted(*a, real=real, index=index, **k):
            with counting:
                where[index, int(os.getpid() != parent)] += 1
            return real(*a, **k)

        for module in modules:  # (the workers' task calls prefilter's name, area_average gpu_cube's)
            monkeypatch.setattr(module, name, noted)
    parent = os.getpid()
    if not gpu_cube.sums_texels(environment, 8):
        pytest.skip("level 0 of this map is not summed from texels")
    two = prefilter.prefilter_levels(environment, 8, 4, layout="gpu", jobs=2, quality=prefilter.PrefilterQuality(
        finest=32))
    one = prefilter.prefilter_levels(environment, 8, 4, layout="gpu", jobs=1, quality=prefilter.PrefilterQuality(
        finest=32))
    chunks = len(gpu_cube.area_chunks(environment, 8))
    assert chunks > 1 and where[0].tolist() == [chunks, chunks]  # by the workers at --jobs 2, here at --jobs 1
    assert where[1, 1] > 1 and where[1, 0] == where[1, 1]  # the texel chunks likewise
    assert all(a.tobytes() == b.tobytes() for a, b in zip(one.levels, two.levels, strict=True))


def test_with_two_jobs_both_processes_sum_tiles(monkeypatch):
    """At --jobs 2 this process and a forked one each sum some of the tiles (tiles slowed down to
    2 ms, so that the second process starts before the first has taken them all)."""
    import os
    import time

    from pbrtool.workers import shared_zeros

    environment, _ = read_source(DATA / "StageEnvLatLong.exr")
    monkeypatch.setattr(convolution, "PARALLEL_MIN_TILES", 1)
    parent, by = os.getpid(), shared_zeros((2,), np.int64)  # tiles summed [here, elsewhere]
    real = convolution._tiles_sum

    def slowed(setup, tiles):
        time.sleep(0.002)
        by[int(os.getpid() != parent)] += 1
        return real(setup, tiles)

    monkeypatch.setattr(convolution, "_tiles_sum", slowed)
    prefilter.prefilter_levels(environment, 8, 4, layout="gpu", jobs=2)
    assert by[0] > 0 and by[1] > 0


def test_an_error_on_the_thread_beside_the_clusters_is_raised_as_itself(monkeypatch):
    environment, _ = read_source(DATA / "StageEnvLatLong.exr")

    def fails(*args, **kwargs):
        raise ValueError("level 0 failed")

    monkeypatch.setattr(prefilter, "_level_zero", fails)
    with pytest.raises(ValueError, match="level 0 failed"):
        prefilter.prefilter_levels(environment, 8, 4, layout="gpu", jobs=2)


@pytest.mark.parametrize("layout", ["cube", "latlong", "gpu"])
@pytest.mark.parametrize("many", [False, True])  # level 0 in one worker, or (a map over PARALLEL_TEXELS) in pieces
def test_every_layout_and_a_subset_of_levels_the_same_with_one_or_two_workers(monkeypatch, layout, many):
    """Whichever way the workers share level 0, the SH and the clusters (the layout and the map's
    size choose it), the levels asked for are those of one process to the byte and the others
    stay None (StageEnvLatLong, a 2x2 face level 0 for a fast test)."""
    environment, _ = read_source(DATA / "StageEnvLatLong.exr")
    if many:
        texels_in_chunks(monkeypatch, environment.image.shape[1] * 16)
        monkeypatch.setattr(prefilter, "PARALLEL_TEXELS", 0)
    monkeypatch.setattr(convolution, "PARALLEL_MIN_TILES", 1)
    for needed in (None, {0, 3}, {2, 3}):
        calls = {1: [], 2: []}
        one = prefilter.prefilter_levels(environment, 8, 4, layout=layout, needed=needed, jobs=1, sh=True,
                                         progress=calls[1].append)
        two = prefilter.prefilter_levels(environment, 8, 4, layout=layout, needed=needed, jobs=2, sh=True,
                                         progress=calls[2].append)
        for k, (a, b) in enumerate(zip(one.levels, two.levels, strict=True)):
            assert (a is None) == (b is None) == (needed is not None and k not in needed)
            assert a is None or a.tobytes() == b.tobytes()
        assert one.sh.tobytes() == two.sh.tobytes()
        assert calls[1] == calls[2] == [1] * 4  # a report a level, asked for or not


def share_faces(work, *, main_first: bool = False, fails_on_main: bool = False):
    """prefilter._SharedFaces between a level-0 thread and this one: the thread starts the faces,
    this one helps. With `main_first`, the thread's first face waits until this thread has made
    one (so both make faces whatever the timing). (the thread's result or error, who made each
    face: True for this thread, the error help raised)."""
    import threading

    faces = prefilter._SharedFaces(threading.Condition())
    started, helped, made, out = threading.Event(), threading.Event(), {}, {}

    def noted(face):
        here = threading.current_thread() is threading.main_thread()
        if not here and main_first and face == 0:
            started.set()
            assert helped.wait(10)
        if here and fails_on_main:
            helped.set()
            raise ValueError("face failed")
        result = work(face)
        made[face] = here
        if here:
            helped.set()
        return result

    def level() -> None:
        try:
            out["faces"] = faces(noted)
        except ValueError as error:
            out["error"] = error
        started.set()

    thread = threading.Thread(target=level)
    thread.start()
    assert started.wait(10)
    raised = None
    try:
        faces.help()
    except ValueError as error:
        raised = error
    thread.join(10)
    assert not thread.is_alive()
    return out.get("faces", out.get("error")), made, raised


def test_two_threads_share_level_zeros_faces_and_give_them_back_in_order():
    """Whoever makes which face, the six come back in face order; a face is made once."""
    work = lambda face: np.full(3, float(face))
    faces, made, raised = share_faces(work, main_first=True)
    assert raised is None and sorted(made) == list(range(6))
    assert [float(f[0]) for f in faces] == [0, 1, 2, 3, 4, 5]
    assert made[0] is False and made[1] is True  # the thread's first face, this thread's first help
    alone, made, _ = share_faces(work)  # help may come after the thread has made them all
    assert [float(f[0]) for f in alone] == [0, 1, 2, 3, 4, 5] and sorted(made) == list(range(6))


def test_an_error_in_a_helped_face_reaches_both_threads_without_a_hang():
    faces, made, raised = share_faces(lambda face: np.zeros(1), main_first=True, fails_on_main=True)
    assert isinstance(raised, ValueError) and faces is raised  # the same error, in the level-0 thread too
    assert made == {0: False}  # the thread took no face after the error


def test_help_with_no_faces_to_share_returns_at_once():
    """Level 0 summed from texels (no faces to share) or not begun: help takes nothing."""
    import threading

    prefilter._SharedFaces(threading.Condition()).help()


@pytest.mark.parametrize("layout", ["gpu", pytest.param("cube", marks=pytest.mark.slow),
                                    pytest.param("latlong", marks=pytest.mark.slow)])
def test_with_two_jobs_the_planning_thread_helps_with_a_supersampled_level_zero(monkeypatch, layout):
    """Faces as fine as the map's texels (64 from StageEnvLatLong's 256 x 128) take supersampled
    lookups: at --jobs 2 the planning thread makes some of level 0's faces once its plan is done
    (each face slowed by 0.2 s, longer than the plan), and the levels are those of one thread to
    the byte."""
    import threading
    import time

    from pbrtool.ibl import gpu_cube

    environment, _ = read_source(DATA / "StageEnvLatLong.exr")
    assert not gpu_cube.sums_texels(environment, 64)
    one = prefilter.prefilter_levels(environment, 64, 3, layout=layout, jobs=1)
    by_main = []
    real = prefilter._SharedFaces.__call__

    def slowed(self, work):
        def face(index):
            time.sleep(0.2)
            by_main.append(threading.current_thread() is threading.main_thread())
            return work(index)
        return real(self, face)

    monkeypatch.setattr(prefilter._SharedFaces, "__call__", slowed)
    two = prefilter.prefilter_levels(environment, 64, 3, layout=layout, jobs=2)
    assert len(by_main) == 6 and True in by_main and False in by_main
    assert all(a.tobytes() == b.tobytes() for a, b in zip(one.levels, two.levels, strict=True))


@pytest.mark.parametrize("layout", ["cube", "latlong", "gpu"])
def test_prefilter_directions_at_a_levels_texels_are_that_level(layout):
    """What the accuracy benchmark measures, prefilter_directions at any directions for a level's
    texel spacing, is what the level's texels hold: at their own directions, the same bytes (the
    benchmark's figures are then those of the files; the accuracy itself is tested against brute
    force above)."""
    environment, _ = read_source(DATA / "StageEnvLatLong.exr")
    quality = prefilter.PrefilterQuality()
    result = prefilter.prefilter_levels(environment, 8, 4, layout=layout, quality=quality)
    pyramid = convolution.LazyPyramid(environment, prefilter.finest_face(
        environment, float(result.roughness[1] ** 2), quality))
    for k in (1, 3):
        w = 8 >> k
        shape, d = prefilter._level_directions(layout, w, True)
        alpha = float(result.roughness[k] ** 2)
        values = prefilter.prefilter_directions(d, alpha, pyramid, quality, prefilter.level_spacing(layout, w))
        assert values.reshape(*shape, 3).astype(np.float32).tobytes() == result.levels[k].tobytes()


@pytest.mark.parametrize("roughness, levels, lod", [(0.0, 5, 0.0), (1.0, 5, 4.0), (0.5, 5, 3.0), (0.3, 9, 4.08),
                                                    (0.0, 1, 0.0), (1.0, 1, 0.0)])
def test_filaments_lod_from_roughness(roughness, levels, lod):
    """Filament's mip level for a perceptual roughness r among L levels: (L - 1) r (2 - r)."""
    from pbrtool.ibl.levels import levels_read, lod_for

    assert lod_for(roughness, levels) == pytest.approx(lod, abs=1e-12)
    assert levels_read(roughness, levels) == {int(np.floor(lod)), int(np.ceil(lod))}


def test_one_or_two_levels_are_the_mirror_then_roughness_one():
    """With L = 1 the only level is the mirror; with L = 2, r = 0 and 1 (Filament's lod = (L-1) r (2-r))."""
    assert prefilter.level_roughness(1).tolist() == [0.0]
    assert prefilter.level_roughness(2).tolist() == [0.0, 1.0]


def test_the_lobe_of_cosines_rounded_past_one_is_its_peak_and_behind_it_zero():
    """Dot products of float32 unit vectors land up to a few 1e-7 past +-1: there the lobe is its
    value at +-1 (the peak, D = 1/(pi alpha^2); zero behind), not NaN or a neighbour's value."""
    alpha = 1e-3
    peak = prefilter.ggx_lobe(np.array([1.0]), alpha)[0]
    assert peak == pytest.approx(1 / (np.pi * alpha**2), rel=1e-9)
    assert prefilter.ggx_lobe(np.array([1.0 + 2e-7]), alpha)[0] == peak
    behind = prefilter.ggx_lobe(np.array([-1.0 - 2e-7, -1.0 - 1e-15, -1.0]), 0.3)
    assert np.isfinite(behind).all() and not behind.any()


@pytest.mark.parametrize("w", [1, 8, 256])
def test_level_spacing_is_the_distance_between_neighbouring_texels(w):
    """Lat-long (4w x 2w): the angle between neighbouring rows, pi/(2w - 1). Cube faces: the distance on
    the face's plane between neighbouring texels at its middle, 2/(w - 1) edge-sampled, 2/w for GPU
    texel centers (at unit distance: the chord, to first order)."""
    if w > 1:
        d = latlong_directions(4 * w, 2 * w)
        assert prefilter.level_spacing("latlong", w) == pytest.approx(np.arccos(d[w - 1, 0] @ d[w, 0]), rel=1e-9)
        assert prefilter.level_spacing("cube", w) == pytest.approx(np.diff(np.linspace(-1, 1, w))[0], rel=1e-12)
    else:
        assert prefilter.level_spacing("latlong", 1) == pytest.approx(np.pi)  # a 4 x 2 map: its two rows, the poles
    centers = 2 * (np.arange(w + 1) + 0.5) / w - 1
    assert prefilter.level_spacing("gpu", w) == pytest.approx(centers[1] - centers[0], rel=1e-12)


def _first_power_of_two_from_4(x):
    face = 4
    while face < x:
        face *= 2
    return face


@pytest.mark.parametrize("width, alpha", [(64, 0.5), (64, 1e-4), (512, 0.01), (512, 1.0), (96, 1e-3), (512, None)])
def test_the_finest_clusters_are_as_fine_as_the_source_or_the_sharpest_lobe_needs(width, alpha):
    """finest_face: doubling from 4, the first face at least as fine as the source's texels
    (source_face) or as 4 ratio / alpha, whichever comes first."""
    env = Environment("latlong", np.ones((width // 2, width, 3), np.float32))
    quality = prefilter.PrefilterQuality("default")
    ratio = quality.convolution.ratio
    if alpha is None:  # 4 ratio / alpha exactly a power of two: that face is enough
        alpha = ratio / 8
    source = convolution.source_face(env)
    assert source == _first_power_of_two_from_4(np.sqrt(width * width / 2 / 6))  # 6 S^2 cells >= the texels
    expected = min(_first_power_of_two_from_4(4 * ratio / alpha), source)
    assert prefilter.finest_face(env, alpha, quality) == expected


def _smooth_map(width=128):
    d = latlong_directions(width, width // 2)
    return Environment("latlong", (1.5 + d[..., :1] * [1.0, 0.5, 0.0] + 0.5 * d[..., 2:3] ** 2).astype(np.float32))


def test_the_mirror_level_of_each_layout_is_the_map_averaged_over_its_texels():
    """Level 0 is the map itself, averaged over each output texel's cell: GPU faces as gpu_cube's
    area_average (texel centers, flipped in x without mirroring), the internal cube as
    resample_to_cube, and lat-long levels read from that cube; all float32."""
    from pbrtool.ibl.gpu_cube import area_average

    env = _smooth_map()
    for mirror in (True, False):
        result = prefilter.prefilter_levels(env, 8, 2, layout="gpu", mirror=mirror, needed={0})
        gpu = result.levels[0]
        assert result.clusters == 0 and result.levels[1] is None  # no rough level: no clusters
        assert gpu.dtype == np.float32 and gpu.tobytes() == area_average(env, 8, mirror).tobytes()
    cube = prefilter.prefilter_levels(env, 8, 2, layout="cube", needed={0}).levels[0]
    assert cube.dtype == np.float32 and cube.tobytes() == resample_to_cube(env, 8).tobytes()
    latlong = prefilter.prefilter_levels(env, 8, 2, layout="latlong", needed={0}).levels[0]
    assert latlong.dtype == np.float32 and latlong.shape == (16, 32, 3)
    assert np.allclose(latlong, envmap.cube_lookup(resample_to_cube(env, 8), latlong_directions(32, 16)), atol=1e-6)


@pytest.mark.parametrize("layout, mirror", [("gpu", False), ("latlong", True)])
def test_rough_levels_are_the_lobe_at_each_layouts_texels(layout, mirror):
    """Level k of GPU faces without mirroring (the map flipped in x) and of lat-long levels, against the
    brute-force sum over every source texel at the layout's own texel directions, written out here."""
    from pbrtool.ibl.gpu_cube import face_directions

    env = _smooth_map()
    calls = []
    result = prefilter.prefilter_levels(env, 8, 3, layout=layout, mirror=mirror, progress=calls.append)
    assert calls == [1, 1, 1]  # one call per level
    for k in (1, 2):
        assert result.levels[k].dtype == np.float32
        w = 8 >> k
        if layout == "gpu":
            d = face_directions(w).reshape(-1, 3) * [-1, 1, 1]
        else:
            d = latlong_directions(4 * w, 2 * w).reshape(-1, 3)
        expected = prefiltered_reference(d, env, result.roughness[k] ** 2)
        error = np.abs(result.levels[k].reshape(-1, 3) - expected).max(axis=-1) / expected.max(axis=-1)
        assert error.max() < 0.01, k


@pytest.mark.parametrize("needed", [{2}, {0, 2}])
def test_the_finest_clusters_follow_the_sharpest_rough_level_computed(needed):
    """512 x 256 (source face 256) with level 2 of 5 the sharpest rough one computed (r = 1 - sqrt(1/2),
    alpha = r^2 = 0.086): finest_face gives 4 ratio / alpha = 93 -> 128, so at most 6 x 128^2 clusters,
    against the source's 131,072 texels. The mirror level takes none."""
    env = Environment("latlong", procedural.sky_with_sun(512))
    quality = prefilter.PrefilterQuality("default")
    alpha = (1 - np.sqrt(0.5)) ** 2
    face = min(_first_power_of_two_from_4(4 * quality.convolution.ratio / alpha), convolution.source_face(env))
    assert face == 128
    result = prefilter.prefilter_levels(env, 8, 5, needed=needed, quality=quality)
    assert 6 * 64 * 64 < result.clusters <= 6 * face * face


def test_a_levels_texels_are_prefilter_directions_at_its_spacing():
    """What the benchmark measures (prefilter_directions at a level's directions and texel spacing) is
    what the level holds, to the byte: level 2 of 5 of an internal cube of 64 (faces of 16, texels 2/15
    apart, close enough for the lobe's outer bands to be evaluated on coarser grids)."""
    env = _smooth_map()
    quality = prefilter.PrefilterQuality("default")
    result = prefilter.prefilter_levels(env, 64, 5, layout="cube", needed={2}, quality=quality)
    alpha = float(result.roughness[2] ** 2)
    pyramid = ClusterPyramid.build(env, prefilter.finest_face(env, alpha, quality))
    expected = prefilter.prefilter_directions(envmap.unit_cube_directions(16), alpha, pyramid, quality, 2 / 15)
    assert result.levels[2].tobytes() == expected.reshape(6, 16, 16, 3).astype(np.float32).tobytes()


@pytest.mark.parametrize("jobs", [1, 2])
def test_each_levels_band_setups_are_made_once_and_each_level_reported_done(monkeypatch, jobs):
    """prefilter_levels makes the setups of every convolved level once, in its plan (beside level
    0's thread at --jobs 2), and convolve_many sums those without making its own; convolve_many
    tells `done` each request's index once, as its sums are in."""
    environment, _ = read_source(DATA / "StageEnvLatLong.exr")
    made = []
    real = convolution._band_setups

    def counted(*args, **kwargs):
        made.append(args[1])  # the request's alpha
        return real(*args, **kwargs)

    monkeypatch.setattr(convolution, "_band_setups", counted)
    result = prefilter.prefilter_levels(environment, 8, 4, layout="gpu", jobs=jobs)
    assert sorted(made) == sorted(float(r**2) for r in result.roughness[1:])  # levels 1-3, one each
    pyramid = convolution.LazyPyramid(environment)
    quality = convolution.ConvolutionQuality()
    requests = []
    for alpha in (0.3, 0.6, 0.9):
        d = unit_vectors(40, seed=int(alpha * 10))
        requests.append((d, alpha, 0.25, convolution.plan_bands(alpha, pyramid, quality, 0.25)))
    done = []
    values = convolution.convolve_many(requests, quality, jobs, done=done.append)
    assert sorted(done) == [0, 1, 2] and [len(v) for v in values] == [40, 40, 40]
