"""Print the Filament agreement table of docs/filament.md: each material of tests/engine/test_filament.py
under each captured map, `pbrtool preview --mode fast --target mobile` against Filament's render
of the `pbrtool convert` sphere (median and p90 of the per-pixel luminance difference).

    python -m tests.engine.agreement
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from tests.engine import harness
from tests.engine.test_filament import (
    MAPS,
    MATERIAL_CASES,
    SIZE,
    convert,
    ok,
    preview,
    relative_errors,
    run_pbrtool,
    sphere_mask,
)


def main() -> int:
    reason = harness.missing()
    if reason:
        print(reason, file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        engine = harness.Filament(work)
        try:
            for name, path in MAPS.items():
                ok(run_pbrtool("prefilter", path, "--format", "ktx", "-o", name, "-q", cwd=work))
            print(f"| material | {' | '.join(f'{path.name}: median, p90' for path in MAPS.values())} |")
            print("|---|" + "---|" * len(MAPS))
            for name, (material, what) in MATERIAL_CASES.items():
                source = work / f"{name}.json"
                source.write_text(json.dumps(material))
                glb = convert(work, source, f"{name}.glb")
                cells = []
                for map_name in MAPS:
                    expected = preview(work, source, work / map_name, f"{name}_{map_name}.exr")
                    render = engine.render(gltf=glb, folder=work / map_name, size=SIZE)
                    median, p90 = relative_errors(render.radiance, expected, sphere_mask(SIZE))
                    cells.append(f"{median:.2%}, {p90:.2%}")
                print(f"| {name} ({what}) | {' | '.join(cells)} |", flush=True)
        finally:
            engine.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
