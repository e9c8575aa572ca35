"""What many test modules share: where things are, how to run the command line as users do, and
the direction sets the numeric tests sample. Plain functions and constants (fixtures built on them
are in tests/conftest.py); nothing here imports pbrtool, so references built on it stay independent."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
MATERIALS = ROOT / "materials"
DATA = ROOT / "tests" / "data" / "openexr-images"
# the console script of the environment running the tests: the command users type
PBRTOOL = str(Path(sys.executable).with_name("pbrtool"))


def run_pbrtool(*args, cwd: Path, stdin: str | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """`pbrtool ARGS...` as a subprocess in `cwd`, text output captured."""
    return subprocess.run([PBRTOOL, *map(str, args)], cwd=cwd, capture_output=True, text=True, input=stdin,
                          timeout=timeout)


def fast_lane_keeps(cases: list, keep: int = 1) -> list:
    """Parametrize cases of a test that starts real processes: the first `keep` run in the fast lane,
    the rest are marked slow (CI runs them all). The fast lane is the in-process tests (mutation
    testing's, which a subprocess running the installed code cannot serve) and a few such cases."""
    return [*cases[:keep], *(pytest.param(*(case if isinstance(case, tuple) else (case,)), marks=pytest.mark.slow)
                             for case in cases[keep:])]


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def unit_vectors(count: int = 200, seed: int = 0) -> np.ndarray:
    """`count` directions uniform on the sphere (normalized Gaussians), reproducible by seed."""
    d = np.random.default_rng(seed).normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def texels_in_chunks(monkeypatch, texels: int) -> None:
    """Make Environment.texels (and row_chunks) yield `texels` texels (whole rows) at a time, to reach the code paths
    that only maps larger than one default chunk take."""
    from pbrtool.ibl.environment import Environment

    whole = Environment.row_chunks
    monkeypatch.setattr(Environment, "row_chunks", lambda self, chunk=0: whole(self, chunk=texels))


def spy_on_environment(monkeypatch) -> dict:
    """Record what Environment is asked: the direction arrays passed to lookup ("lookups") and how
    often its texels are walked ("texels")."""
    from pbrtool.ibl.environment import Environment

    seen = {"lookups": [], "texels": 0}
    lookup, row_chunks = Environment.lookup, Environment.row_chunks

    def spied_lookup(self, directions):
        seen["lookups"].append(np.array(directions))
        return lookup(self, directions)

    def spied_row_chunks(self, *args, **kwargs):  # every walk over the texels splits them first
        seen["texels"] += 1
        return row_chunks(self, *args, **kwargs)

    monkeypatch.setattr(Environment, "lookup", spied_lookup)
    monkeypatch.setattr(Environment, "row_chunks", spied_row_chunks)
    return seen


def latlong_solid_angles(width: int, height: int) -> np.ndarray:
    """Each lat-long pixel's cell, written out here: a latitude band of pi/(H-1) (half bands at the
    poles) times 2 pi/(W-1) of longitude (half columns at the first and last)."""
    lat = np.pi / 2 - np.pi * np.arange(height) / (height - 1)
    half = np.pi / (2 * (height - 1))
    band = np.sin(np.minimum(lat + half, np.pi / 2)) - np.sin(np.maximum(lat - half, -np.pi / 2))
    column = np.full(width, 2 * np.pi / (width - 1))
    column[[0, -1]] /= 2
    return band[:, None] * column[None, :]


def latlong_directions(width: int, height: int) -> np.ndarray:
    """OpenEXR's lat-long texel directions (DESIGN.md), written out here: row 0 is +y, the first
    column -z's far side, longitude decreasing left to right."""
    lat = np.pi / 2 - np.pi * np.arange(height) / (height - 1)
    lon = np.pi - 2 * np.pi * np.arange(width) / (width - 1)
    lon, lat = np.meshgrid(lon, lat)
    return np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), np.cos(lon) * np.cos(lat)], -1)


def refused(read, path: Path, content: bytes | str, says: str, error: type[BaseException]) -> BaseException:
    """Write `content` (bytes or text) to `path` and check that read(path) raises `error` whose
    message matches `says` and starts with the path (a user's one-line error names the file)."""
    path = Path(path)
    path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
    with pytest.raises(error, match=says) as raised:
        read(path)
    assert str(raised.value).startswith(f"{path}: ")
    return raised.value


def write_raw_exr(path: Path, image: np.ndarray, channels=None, attributes: dict[str, str] | None = None) -> Path:
    """A float32 OpenEXR written with OpenImageIO directly, NaN and infinity included (pbrtool's own
    writer refuses them): for inputs as a broken renderer or capture leaves them. `attributes`:
    string header attributes (a textureformat tag, a pbrtool:table name)."""
    import OpenImageIO as oiio

    image = np.ascontiguousarray(image, np.float32)
    spec = oiio.ImageSpec(image.shape[1], image.shape[0], image.shape[2], oiio.FLOAT)
    if channels is not None:
        spec.channelnames = tuple(channels)
    for name, value in (attributes or {}).items():
        spec.attribute(name, value)
    output = oiio.ImageOutput.create(str(path))
    assert output.open(str(path), spec) and output.write_image(image), oiio.geterror()
    output.close()
    return Path(path)
