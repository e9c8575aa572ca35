"""The import graph follows DESIGN.md's layers: every import of a pbrtool module (at module level
or inside a function) points to a lower layer or within its own package, there are no cycles,
only pbrtool/cli imports click, and imports inside functions exist only in the marked lazy
places. Read from the source with `ast`, so nothing is imported to check it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "pbrtool"

# lower number = lower layer; a module may import its own package and lower layers only
LAYERS = {
    "pbrtool": 0,  # the package root: its version
    "pbrtool.errors": 0,
    "pbrtool.workers": 0,
    "pbrtool.shading": 1,
    "pbrtool.colour_science": 2,
    "pbrtool.material": 3,
    "pbrtool.ibl": 4,
    "pbrtool.render": 5,
    "pbrtool.io": 6,
    "pbrtool.lazy": 7,
    "pbrtool.scene": 8,
    "pbrtool.lint": 9,
    "pbrtool.jobs": 10,
    "pbrtool.api": 11,
    "pbrtool.cli": 12,
    "pbrtool.__main__": 13,
}

# where an import inside a function is allowed: the one lazy accessor per heavy dependency
LAZY_PLACES = {
    ("pbrtool.colour_science", "colour"),
    ("pbrtool.lazy", "dask"),
    ("pbrtool.lazy", "distributed"),
    ("pbrtool.lazy", "pbrtool.io.environments"),
    # textures and glTF assets need NumPy, OpenImageIO and pygltflib: linting constant materials does not
    ("pbrtool.lint.engine", "pbrtool.lint.assets"),
    ("pbrtool.jobs.lint", "pbrtool.io.images"),
    # pathspec (gitignore patterns) only where folders are walked: not for linting one file
    ("pbrtool.io.files", "pathspec"),
    ("pbrtool.workers", "multiprocessing"),
    ("pbrtool.workers", "ctypes"),  # mallopt, for the computing commands only
    # share_work's: a worker's exception, its pipes, the arrays it shares (`lint` loads none)
    ("pbrtool.workers", "pickle"),
    ("pbrtool.workers", "select"),
    ("pbrtool.workers", "mmap"),
    ("pbrtool.workers", "numpy"),
    ("pbrtool.ibl.prefilter", "threading"),  # level 0 beside the clusters, with jobs > 1 only
    # tqdm (and the package metadata it reads) only where a progress bar may show: a terminal, no --quiet
    ("pbrtool.cli.progress", "tqdm"),
    # bake-dfg imports its writers (OpenImageIO) while its workers compute
    ("pbrtool.jobs.dfg", "pbrtool.io.dfg_files"),
    # pygltflib (90 ms) for .glb containers and writing glTF only: previews of .json materials need none
    ("pbrtool.io.gltf", "pygltflib"),
    # pickle for the color-conversion helper's messages only: `pbrtool --help` and lint do without
    ("pbrtool.colour_science", "pickle"),
    ("pbrtool.colour_science", "importlib.util"),  # the helper's partial import of colour-science
    # the prefilter machinery and the engine-file readers only where a preview prefilters or reads
    # an engine file: a reference (Monte Carlo) preview starts without them
    ("pbrtool.jobs.lighting", "pbrtool.ibl.prefilter"),
    ("pbrtool.jobs.lighting", "pbrtool.io.filament_ibl"),
    ("pbrtool.jobs.lighting", "pbrtool.io.ktx"),
    ("pbrtool.jobs.distributed", "socket"),  # the scheduler's port is probed with --scheduler only
    # scene models and loading for scene files only: `pbrtool lint one.json` needs neither
    ("pbrtool.lint.scene_rules", "pbrtool.scene.loading"),
    ("pbrtool.lint.scene_rules", "pbrtool.scene.schema"),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(tree: ast.AST, module: str) -> list[tuple[str, bool]]:
    """(imported module, inside a function) for every import statement."""
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend((alias.name, in_function) for alias in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:  # relative import
                    base = ".".join(module.split(".")[: -child.level] + ([base] if base else []))
                found.append((base, in_function))
                # `from pbrtool.ibl import envmap` imports the module pbrtool.ibl.envmap too
                found.extend((f"{base}.{alias.name}", in_function) for alias in child.names
                             if f"{base}.{alias.name}" in MODULES)
            visit(child, nested)

    visit(tree, False)
    return found


MODULES = {_module_name(p) for p in PACKAGE.rglob("*.py")}


def _graph() -> dict[str, list[tuple[str, bool]]]:
    return {_module_name(p): _imports(ast.parse(p.read_text(encoding="utf-8")), _module_name(p))
            for p in sorted(PACKAGE.rglob("*.py"))}


def _layer(module: str) -> tuple[str, int]:
    best = max((name for name in LAYERS if module == name or module.startswith(name + ".")), key=len)
    return best, LAYERS[best]


GRAPH = _graph()


def test_every_module_has_a_layer():
    assert all(_layer(m) for m in GRAPH)
    assert len(GRAPH) > 50  # the walk found the package


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_point_down_the_layers(module):
    package, rank = _layer(module)
    for target, _ in GRAPH[module]:
        if not target.startswith("pbrtool"):
            continue
        target_package, target_rank = _layer(target)
        assert target_package == package or target_rank < rank, f"{module} imports {target} (a higher layer)"


def test_only_the_command_line_imports_click():
    users = {m for m, imports in GRAPH.items() if any(t == "click" or t.startswith("click.") for t, _ in imports)}
    assert users and all(m.startswith("pbrtool.cli") for m in users), sorted(users)


def test_nothing_outside_the_command_line_imports_it():
    for module, imports in GRAPH.items():
        if not module.startswith("pbrtool.cli") and module != "pbrtool.__main__":
            assert not any(t.startswith("pbrtool.cli") for t, _ in imports), module


def test_imports_inside_functions_only_in_the_lazy_places():
    inside = {(m, t) for m, imports in GRAPH.items() for t, nested in imports if nested}
    assert inside == LAZY_PLACES


def test_the_module_graph_has_no_cycle():
    edges = {m: {t for t, _ in imports if t in GRAPH and t != m} for m, imports in GRAPH.items()}
    state: dict[str, int] = {}

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path, node, nxt]))
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node, [])


def test_a_planted_upward_import_is_caught(tmp_path):
    """The checker itself can fail: an io module importing the CLI is reported."""
    tree = ast.parse("def f():\n    from pbrtool.cli.main import main\n")
    imports = _imports(tree, "pbrtool.io.images")
    assert imports == [("pbrtool.cli.main", True)]
    target_package, target_rank = _layer(imports[0][0])
    assert target_rank > _layer("pbrtool.io.images")[1]


def test_the_command_line_calls_jobs_and_nothing_lower():
    allowed = ("pbrtool.cli", "pbrtool.jobs", "pbrtool.errors")
    for module, imports in GRAPH.items():
        if module.startswith("pbrtool.cli"):
            for target, _ in imports:
                if target.startswith("pbrtool"):
                    assert target == "pbrtool" or target.startswith(allowed), f"{module} imports {target}"


def test_only_io_touches_openimageio_and_shading_imports_only_numpy():
    for module, imports in GRAPH.items():
        targets = {t.split(".")[0] for t, _ in imports}
        if "OpenImageIO" in targets:
            assert module.startswith("pbrtool.io."), module
        if module.startswith("pbrtool.shading"):
            assert targets <= {"numpy", "__future__", "dataclasses", "typing", "math", "pbrtool"}, (module, targets)
            assert all(t.startswith("pbrtool.shading") for t, _ in imports if t.startswith("pbrtool.")), module
