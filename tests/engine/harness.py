"""Filament's WebAssembly build in headless Chromium, as a test fixture: render a glTF asset under
a KTX 1 IBL folder and get the frame back as linear float radiance (tests/engine/README.md).

The page and Filament are served on 127.0.0.1 only; Chromium is Debian's (found on PATH or named
by PBRTOOL_CHROMIUM), driven by Playwright for Python with `executable_path` (no browser
download); Filament is npm's package at the version pinned in tests/engine/package.json,
installed by `npm ci --prefix tests/engine` (or found through PBRTOOL_FILAMENT).
"""

from __future__ import annotations

import base64
import functools
import http.server
import json
import os
import shutil
import threading
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np

HERE = Path(__file__).resolve().parent
FILAMENT_VERSION = json.loads((HERE / "package.json").read_text())["dependencies"]["filament"]

# Chromium as a headless software renderer: WebGL 2 through ANGLE on SwiftShader, and none of the
# background services that would try to reach the network
CHROMIUM_ARGS = [
    "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
    "--disable-background-networking", "--disable-component-update", "--disable-sync", "--disable-quic",
    "--no-first-run", "--disable-default-apps", "--disable-extensions",
]


def npm_package(name: str, folder: Path | None = None) -> Path | None:
    """The folder of npm package `name` (in tests/engine/node_modules, or `folder`) at the version
    package.json pins, or None."""
    folder = folder or HERE / "node_modules" / name
    manifest = folder / "package.json"
    wanted = json.loads((HERE / "package.json").read_text())["dependencies"][name]
    if manifest.is_file() and json.loads(manifest.read_text()).get("version") == wanted:
        return folder
    return None


def filament_dir() -> Path | None:
    """npm's filament at the pinned version (PBRTOOL_FILAMENT may name its folder), or None."""
    named = os.environ.get("PBRTOOL_FILAMENT")
    return npm_package("filament", Path(named) if named else None)


def chromium_path() -> str | None:
    return os.environ.get("PBRTOOL_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


def missing() -> str | None:
    """Why the engine tests cannot run here, or None."""
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright for Python is not installed (pip install playwright)"
    if chromium_path() is None:
        return "no chromium on PATH (Debian: apt-get install chromium)"
    if filament_dir() is None:
        return f"npm's filament {FILAMENT_VERSION} is not installed (npm ci --prefix tests/engine)"
    for name in ("three", "@khronosgroup/gltf-viewer"):
        if npm_package(name) is None:
            return f"npm's {name} is not installed (npm ci --prefix tests/engine)"
    return None


PAGE_FILES = ("page.html", "render.js", "ktx2.html", "ktx2.js")


class _Handler(http.server.SimpleHTTPRequestHandler):
    """Serves the page, Filament's package and one folder of files (under /files/)."""

    def __init__(self, *args, roots: dict[str, Path], **kwargs):
        self.roots = roots
        super().__init__(*args, directory=str(HERE), **kwargs)

    def translate_path(self, path: str) -> str:
        parts = [part for part in unquote(urlsplit(path).path).split("/") if part]
        if not parts or any(part in (".", "..") for part in parts):
            return str(HERE / "missing")
        root = self.roots.get(parts[0])
        if root is not None:
            return str(root.joinpath(*parts[1:]))
        if len(parts) == 1 and parts[0] in PAGE_FILES:
            return str(HERE / parts[0])
        return str(HERE / "missing")

    def log_message(self, *args) -> None:  # quiet
        pass


@dataclass
class Render:
    radiance: np.ndarray  # [H, W, 3] float32, top row first
    alpha: np.ndarray  # [H, W]
    frames: int
    messages: list[str] = field(default_factory=list)


class EngineError(RuntimeError):
    """The page reported an error (Filament aborted, a file did not load, ...)."""

    def __init__(self, error: str, messages: list[str]):
        super().__init__(error + ("\n" + "\n".join(messages) if messages else ""))
        self.error = error
        self.messages = messages


class Filament:
    """One browser for many renders; each render gets a fresh page (and Filament engine)."""

    def __init__(self, files: Path):
        from playwright.sync_api import sync_playwright

        self.files = files
        handler = functools.partial(_Handler, roots={
            "filament": filament_dir(), "three": npm_package("three"), "files": files,
            "libktx": npm_package("@khronosgroup/gltf-viewer") / "dist" / "libs"})
        self.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=self.server.serve_forever, daemon=True).start()
        self.base = f"http://127.0.0.1:{self.server.server_address[1]}"
        self.playwright = sync_playwright().start()
        self.browser = self.playwright.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)

    def url(self, path: Path) -> str:
        return "/files/" + "/".join(Path(path).resolve().relative_to(self.files.resolve()).parts)

    def render(self, *, size: int = 128, gltf: Path | None = None, folder: Path | None = None,
               ibl: Path | None = None, sky: Path | None = None, sh=None, fov: float | None = None,
               intensity: float = 1.0, half_extent: float = 1.05, max_frames: int = 12,
               timeout: float = 120) -> Render:
        """Render `gltf` (a .glb or .gltf under `files`) lit by a KTX 1 folder's IBL (with its SH
        through irradianceSh(3, sh)) in front of its skybox, with pbrtool's preview camera."""
        if folder is not None:
            ibl = ibl or folder / f"{folder.name}_ibl.ktx"
            sky = sky or folder / f"{folder.name}_skybox.ktx"
        job = {
            "width": size, "height": size, "fov": fov, "halfExtent": half_extent, "intensity": intensity,
            "gltf": self.url(gltf) if gltf else None, "ibl": self.url(ibl) if ibl else None,
            "sky": self.url(sky) if sky else None, "sh": sh, "maxFrames": max_frames,
        }
        from playwright.sync_api import TimeoutError as PlaywrightTimeout

        page = self.browser.new_page()
        try:
            page.goto(self.base + "/page.html")
            page.wait_for_function("window.Filament !== undefined && window.startJob !== undefined")
            page.evaluate("(job) => window.startJob(job)", job)
            try:
                page.wait_for_function("window.result !== null", timeout=timeout * 1000)
            except PlaywrightTimeout:
                stage = page.evaluate("window.jobStage()")
                messages = page.evaluate("window.engineMessages")
                raise EngineError(f"no result in {timeout} s (at {stage})", messages) from None
            result = page.evaluate("window.result")
        finally:
            page.close()
        if "error" in result:
            raise EngineError(result["error"], result["messages"])
        pixels = np.frombuffer(base64.b64decode(result["pixels"]), dtype=np.float32).reshape(size, size, 4)
        pixels = pixels[::-1]  # OpenGL's rows start at the bottom
        return Render(pixels[..., :3].copy(), pixels[..., 3].copy(), result["frames"], result["messages"])

    def probe_ktx2(self, viewer: str, path: Path, levels: int = 0, fov: float = 45.0, timeout: float = 60) -> dict:
        """What `viewer` ("libktx": Khronos' KTX library as the glTF Sample Viewer uses it, with the
        first `levels` levels read back from the GPU; "libktx-sky": its cube drawn behind a pinhole
        camera of `fov` degrees at `levels` x `levels` pixels; "three": three.js's KTX2Loader;
        "filament": Filament's Ktx2Reader) makes of a KTX2 file: the page's report (or its error)."""
        page = self.browser.new_page()
        try:
            page.goto(self.base + "/ktx2.html")
            page.wait_for_function("window.probeKtx2 !== undefined && window.Filament !== undefined",
                                   timeout=timeout * 1000)
            return page.evaluate("([viewer, url, levels, fov]) => window.probeKtx2(viewer, url, levels, fov)",
                                 [viewer, self.url(path), levels, fov])
        finally:
            page.close()

    def close(self) -> None:
        self.browser.close()
        self.playwright.stop()
        self.server.shutdown()
        self.server.server_close()
