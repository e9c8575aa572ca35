"""End-to-end speed-accuracy trade-off of a scene bake, stage by stage, on the reference scene
(examples/reference_scene: the library's metals, dielectrics, clear coat and cloth under the
sky-plus-sun map). For each quality: the error each stage reached (DFG: measured max abs error;
prefilter: median / p90 relative error against brute force at 24 directions; SH: median relative
irradiance error against brute force; preview: relative RMSE of the fast preview against a
1024-spp reference render) and the time it took. With matplotlib installed, also writes
benchmarks/scene_tradeoff.png (error against time).

Run by hand: python benchmarks/scene_tradeoff.py
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "examples" / "reference_scene"


def main() -> None:
    from pbrtool.ibl.brute_force import irradiance_reference
    from pbrtool.ibl.environment import Environment
    from pbrtool.ibl.irradiance import sh_irradiance
    from pbrtool.io.environments import read_environment
    from pbrtool.io.images import read_image
    from pbrtool.jobs.scene import bake_scene
    from pbrtool.render.model import DfgTable
    from pbrtool.render.preview import PreviewSettings, render_preview
    from pbrtool.scene.loading import load_scene
    from pbrtool.shading import sh

    if not (SCENE / "sky.exr").exists():
        subprocess.run([sys.executable, str(SCENE / "make_sky.py")], check=True)
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder) / "reference_scene"
        shutil.copytree(SCENE, work, ignore=shutil.ignore_patterns("out"))
        shutil.copytree(ROOT / "materials", Path(folder) / "materials")
        document = json.loads((work / "scene.json").read_text())
        document["materials"] = [m.replace("../../materials", "../materials") for m in document["materials"]]
        env_image = read_environment(work / "sky.exr").image
        env = Environment("latlong", env_image)
        for quality in ("draft", "default", "high"):
            document["quality"] = quality
            document["output"] = f"out_{quality}"
            (work / "scene.json").write_text(json.dumps(document))
            loaded = load_scene(work / "scene.json")
            start = time.perf_counter()
            manifest = bake_scene(loaded, force=True)
            total = time.perf_counter() - start
            by_kind = {e["kind"]: e for e in manifest["outputs"]}
            row = {"quality": quality, "total_s": total}
            for kind, entry in by_kind.items():
                row[f"{kind}_s"] = entry["seconds"]
            row["dfg_error"] = by_kind["dfg"]["error"]["max_abs"]
            row["prefilter_median"] = by_kind["prefilter"]["error"]["median_relative"]
            row["prefilter_p90"] = by_kind["prefilter"]["error"]["p90_relative"]
            rows.append((row, loaded))
        d = np.random.default_rng(0).normal(size=(200, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        reference = irradiance_reference(d, env)
        sh_error = np.abs(sh.evaluate(sh_irradiance(env), d) - reference).max(axis=1) / reference.max(axis=1)
        loaded = rows[-1][1]
        table = DfgTable(read_image(loaded.output / "dfg.exr")[0].astype(np.float64))
        columns = read_image(loaded.output / "preview.exr")[0].shape[1] // 96  # the scene's own chart layout
        truth = render_preview(loaded.inputs(), PreviewSettings(cell=96, columns=columns, mode="reference", spp=1024),
                               env_image, table)
        mask = truth.sphere_mask
        for row, loaded in rows:
            fast, _ = read_image(loaded.output / "preview.exr")
            row["preview_rel_rmse"] = float(np.sqrt(np.mean((fast[mask] - truth.radiance[mask]) ** 2))
                                            / np.sqrt(np.mean(truth.radiance[mask] ** 2)))
    print("| quality | DFG max err | prefilter median / p90 | fast preview rel. RMSE vs 1024 spp | "
          "DFG s | prefilter s | SH s | preview s | total s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row, _ in rows:
        print(f"| {row['quality']} | {row['dfg_error']:.1e} | {100 * row['prefilter_median']:.2f} / "
              f"{100 * row['prefilter_p90']:.2f} % | {row['preview_rel_rmse']:.3f} | {row['dfg_s']:.2f} | "
              f"{row['prefilter_s']:.2f} | {row['sh_s']:.2f} | {row['preview_s']:.2f} | {row['total_s']:.2f} |")
    print(f"SH irradiance (any quality) vs brute force: median {100 * np.median(sh_error):.1f} %, "
          f"p90 {100 * np.percentile(sh_error, 90):.1f} %")
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        if not hasattr(matplotlib, "__version__"):
            raise ImportError("not a real matplotlib")
    except (ImportError, AttributeError):
        print("(matplotlib not installed: no plot; pip install matplotlib)")
        return
    figure, axis = plt.subplots(figsize=(6, 4))
    for key, label in [("dfg", "DFG max abs error"), ("prefilter", "prefilter median rel. error")]:
        times = [r[f"{key}_s"] for r, _ in rows]
        errors = [r["dfg_error"] if key == "dfg" else r["prefilter_median"] for r, _ in rows]
        axis.loglog(times, errors, "o-", label=label)
    axis.set_xlabel("time (s)")
    axis.set_ylabel("error")
    axis.legend()
    figure.tight_layout()
    figure.savefig(ROOT / "benchmarks" / "scene_tradeoff.png", dpi=100)
    print(f"wrote {ROOT / 'benchmarks' / 'scene_tradeoff.png'}")


if __name__ == "__main__":
    main()
