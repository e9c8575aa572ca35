"""Mutation testing as a measured property: the share of mutants the fast lane kills, per module.

    python benchmarks/mutation.py                      # every mutant (hours on 2 cores)
    python benchmarks/mutation.py --sample 40          # 40 random mutants per module, with a 95 % interval
    python benchmarks/mutation.py --report             # print the last run's figures (so far)
    python benchmarks/mutation.py --only render.textured   # the mutants of one module or function
    python benchmarks/mutation.py --resume             # go on with a run that was stopped, where it stopped
                                                       # (from benchmarks/mutation_results.json in a fresh clone)
    python benchmarks/mutation.py --recheck --only ibl.convolution --tests tests/ibl/test_clusters.py
                                                       # survivors against new tests (safe during a run)
    python benchmarks/mutation.py --recheck --with-slow --only ibl.procedural --tests tests/ibl/test_procedural.py
                                                       # the same, counting the slow tests CI runs

It runs mutmut (configured in pyproject.toml, [tool.mutmut]: the modules below, the in-process
tests of the fast lane) in a copy of the repository under build/mutation/, so the checkout is never
touched, then reads mutmut's results and prints, per module, mutants tried, killed (a test failed,
or it ran past its time limit), survived, and not reached by any test. Killed / tried is the kill
rate. Survivors are printed by name unless tests/mutation_equivalent.txt lists them with the reason
they cannot change a result; `mutmut show NAME` in build/mutation/ prints one.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / "build" / "mutation"
EQUIVALENT = ROOT / "tests" / "mutation_equivalent.txt"
MODULES = ["pbrtool/shading", "pbrtool/ibl", "pbrtool/render", "pbrtool/material/derived.py", "pbrtool/lint/rules.py",
           # texel statistics, texture rules, the glTF mapping, color conversion
           "pbrtool/lint/texels.py", "pbrtool/lint/texel_rules.py", "pbrtool/material/gltf_mapping.py",
           "pbrtool/material/color.py",
           # the shared work: the processes that share every parallel loop
           "pbrtool/workers.py",
           # the engine files: the KTX 1 and KTX 2 containers, Filament's IBL folder; the
           # SH and DFG table files
           "pbrtool/io/ktx.py", "pbrtool/io/filament_ibl.py", "pbrtool/io/sh_json.py", "pbrtool/io/dfg_files.py",
           # the readers of the maps users bring
           "pbrtool/io/environments.py"]
KILLED = {1, 3}  # a test failed (mutmut's exit codes)
TIMEOUT = {24, -24, 152, 255, 36}  # past 3x the tests' usual CPU time plus 10 s: a hang, counted as killed
SURVIVED = {0}
NO_TESTS = {5, 33}


def module_of(mutant: str) -> str:
    path = mutant.split(".x", 1)[0].replace(".", "/")
    return next((m for m in MODULES if path == m.removesuffix(".py") or path.startswith(m + "/")), path)


def copy_repository() -> None:
    """The tracked files (and the working tree's edits) into build/mutation/, replacing what was there
    apart from mutmut's own results."""
    WORK.mkdir(parents=True, exist_ok=True)
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split("\n")
    for name in filter(None, files):
        source, target = ROOT / name, WORK / name
        if source.is_file():
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)


# one BLAS thread per worker: mutmut's time limits are CPU seconds, and two workers share the cores
ENVIRONMENT = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "OPENIMAGEIO_THREADS": "1"}


def mutmut(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mutmut", *args], cwd=WORK, env=ENVIRONMENT, **kw)


RECHECKED = WORK / "rechecked.json"
# the verdicts kept in the repository, so a run goes on across sessions and fresh clones: per source
# file, the hash mutmut gave each function and the verdict of each mutant tried; a verdict is used
# again only while its function's hash is unchanged (mutmut's own rule for its cache)
STORE = ROOT / "benchmarks" / "mutation_results.json"


def _rechecked() -> dict[str, int]:
    """The recheck verdicts so far (mutant -> 0, 1 or 36)."""
    return json.loads(RECHECKED.read_text()) if RECHECKED.exists() else {}


def _function_of(mutant: str) -> str:
    """The mangled function a mutant name belongs to, as mutmut keys its hashes ("x_f", "xǁCǁm")."""
    return mutant.rsplit("__mutmut_", 1)[0].rpartition(".")[2]


def save_store() -> None:
    """The run's verdicts so far (mutmut's, and the rechecks') into the repository's store."""
    store = json.loads(STORE.read_text()) if STORE.exists() else {"files": {}}
    rechecked = _rechecked()
    for meta in sorted((WORK / "mutants").rglob("*.py.meta")):
        try:
            data = json.loads(meta.read_text())
        except json.JSONDecodeError:  # mutmut is writing it: the stored entry stays as it was
            continue
        codes = {k: c for k, c in data["exit_code_by_key"].items() if c is not None}
        store["files"][str(meta.relative_to(WORK / "mutants")).removesuffix(".meta")] = {
            "hashes": data["hash_by_function_name"], "codes": dict(sorted(codes.items())),
            "rechecked": {k: c for k, c in sorted(rechecked.items()) if k in data["exit_code_by_key"]}}
    STORE.write_text(json.dumps(store, indent=0, sort_keys=True, ensure_ascii=False) + "\n")


def restore_store() -> int:
    """Put the stored verdicts of unchanged functions back into a freshly prepared run; returns how many."""
    if not STORE.exists():
        return 0
    stored, restored = json.loads(STORE.read_text())["files"], 0
    rechecked = _rechecked()
    for meta in (WORK / "mutants").rglob("*.py.meta"):
        old = stored.get(str(meta.relative_to(WORK / "mutants")).removesuffix(".meta"))
        if old is None:
            continue
        data = json.loads(meta.read_text())
        same = {f for f, h in data["hash_by_function_name"].items() if old["hashes"].get(f) == h}
        for key in data["exit_code_by_key"]:
            if _function_of(key) in same and key in old["codes"] and data["exit_code_by_key"][key] is None:
                data["exit_code_by_key"][key] = old["codes"][key]
                restored += 1
            if _function_of(key) in same and key in old["rechecked"]:
                rechecked[key] = old["rechecked"][key]
        meta.write_text(json.dumps(data))
    RECHECKED.write_text(json.dumps(rechecked, indent=1))
    return restored


def results() -> dict[str, int | None]:
    """Each mutant's verdict: from the run's copy under build/mutation/, or, where there is none (a
    fresh clone), from the stored record (which holds only the mutants tried)."""
    out: dict[str, int | None] = {}
    if not (WORK / "mutants").exists() and STORE.exists():
        for entry in json.loads(STORE.read_text())["files"].values():
            out.update(entry["codes"])
            out.update(entry["rechecked"])
        return out
    for meta in (WORK / "mutants").rglob("*.py.meta"):
        for _ in range(50):  # mutmut rewrites a file after each mutant: read it again if caught mid-write
            try:
                out.update(json.loads(meta.read_text())["exit_code_by_key"])
                break
            except json.JSONDecodeError:
                time.sleep(0.1)
    out.update({name: code for name, code in _rechecked().items() if name in out})
    return out


# the tests that examine each module, for rechecking survivors after tests were added
MODULE_TESTS = {"pbrtool/shading": ["tests/shading", "tests/render/test_physics.py"],
                "pbrtool/ibl": ["tests/ibl", "tests/io/test_ktx.py"],
                "pbrtool/render": ["tests/render", "tests/cli/test_preview.py"],
                "pbrtool/material/derived.py": ["tests/material/test_derived.py", "tests/scene"],
                "pbrtool/lint/rules.py": ["tests/lint", "tests/cli/test_lint.py"],
                "pbrtool/lint/texels.py": ["tests/lint"], "pbrtool/lint/texel_rules.py": ["tests/lint"],
                "pbrtool/material/gltf_mapping.py": ["tests/lint", "tests/material"],
                "pbrtool/material/color.py": ["tests/material", "tests/lint"],
                "pbrtool/workers.py": ["tests/test_workers.py", "tests/ibl/test_prefilter.py", "tests/render"],
                "pbrtool/io/ktx.py": ["tests/io"], "pbrtool/io/filament_ibl.py": ["tests/io"],
                "pbrtool/io/sh_json.py": ["tests/io", "tests/scene"],
                "pbrtool/io/dfg_files.py": ["tests/io", "tests/cli/test_bake_dfg.py", "tests/scene"],
                "pbrtool/io/environments.py": ["tests/io", "tests/ibl", "tests/cli/test_prefilter.py"]}


SCRATCH = ROOT / "build" / "mutation-recheck"  # rechecks run here, so a run in progress is left alone


def _scratch() -> Path:
    """A copy of the run's mutated tree (its code, mutmut's switch) with the current tests."""
    for entry in (WORK / "mutants").iterdir():
        if entry.name == "tests" or entry.suffix == ".json":
            continue
        target = SCRATCH / entry.name
        if entry.is_dir():
            shutil.copytree(entry, target, dirs_exist_ok=True)
        else:
            SCRATCH.mkdir(parents=True, exist_ok=True)
            shutil.copy2(entry, target)
    shutil.copytree(ROOT / "tests", SCRATCH / "tests", dirs_exist_ok=True)
    return SCRATCH


def recheck_survivors(only: list[str], tests: list[str], limit: float = 120.0, slow: bool = False) -> None:
    """Run each survivor or unreached mutant (whose name holds one of `only`, if given) again with the
    mutant switched on, in plain pytest, after new tests were written (mutmut's own run keeps its verdicts). `tests`, if
    given, replaces the module's tests: the new and changed test files are enough, since the
    survivor passed all the others. With `slow`, the slow tests run too (as in CI)."""
    where, known = _scratch(), equivalent()
    rechecked = _rechecked()
    for name, code in sorted(results().items()):
        if code not in SURVIVED | NO_TESTS or name in known or not _picked(name, only):
            continue  # (mutmut sees no test reach code that only forked workers run: a new test may)
        _recheck(name, tests or MODULE_TESTS[module_of(name)], limit, rechecked, where, slow)


def _pytest(tests: list[str], where: Path, slow: bool) -> list[str]:
    """The pytest command of a recheck: `tests` in `where`, the fast lane's unless `slow`."""
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-m", "" if slow else "not slow",
            f"--basetemp={where / '.pytest-tmp'}", *tests]


_CLEAN: set[tuple] = set()  # the test lists seen to pass with no mutant on


def _clean_pass(tests: list[str], where: Path, slow: bool) -> None:
    """The tests must pass on the unmutated code first: a test that fails anyway would 'kill' every mutant."""
    if (tuple(tests), slow) in _CLEAN:
        return
    run = subprocess.run(_pytest(tests, where, slow), cwd=where, capture_output=True,
                         env={**ENVIRONMENT, "MUTANT_UNDER_TEST": ""})
    if run.returncode:
        sys.exit(f"these tests fail with no mutant on, so they cannot recheck one: {' '.join(tests)}\n"
                 + run.stdout.decode()[-3000:])
    _CLEAN.add((tuple(tests), slow))


def _recheck(name: str, tests: list[str], limit: float, rechecked: dict, where: Path, slow: bool = False) -> None:
    """Run `tests` (fast lane only) with mutant `name` on, in a fresh pytest process under a
    wall-clock limit; record 0 (survived), 1 (killed) or 36 (timeout) in `rechecked` and on disk."""
    _clean_pass(tests, where, slow)
    try:
        run = subprocess.run(_pytest(tests, where, slow), cwd=where, capture_output=True,
                             timeout=limit, env={**ENVIRONMENT, "MUTANT_UNDER_TEST": name})
        rechecked[name] = 0 if run.returncode == 0 else 1
        if run.returncode:  # what killed it, for a look
            (WORK / "recheck-logs").mkdir(exist_ok=True)
            (WORK / "recheck-logs" / f"{name}.txt").write_bytes(run.stdout[-4000:] + run.stderr[-2000:])
    except subprocess.TimeoutExpired:
        rechecked[name] = 36
    print(f"rechecked {name}: {({0: 'survived', 1: 'killed'}).get(rechecked[name], 'timeout')}", flush=True)
    RECHECKED.write_text(json.dumps(rechecked, indent=1))
    save_store()


def recheck_timeouts(only: list[str] = (), limit: float = 300.0) -> None:
    """Run the tests of each mutant mutmut timed out again, in a plain pytest process with the mutant
    switched on (no fork from a warmed-up process, a wall-clock limit): mutmut's forked workers were
    seen to spin past their CPU limit on mutants whose tests pass in 3 s. A pass is a survivor, a
    failure a kill, and only a run past `limit` seconds stays a timeout."""
    where = _scratch()
    rechecked = _rechecked()
    for name, code in sorted(results().items()):
        if code not in TIMEOUT or name in rechecked or not _picked(name, only):
            continue
        listed = mutmut("tests-for-mutant", name, capture_output=True, text=True).stdout.split()
        _recheck(name, [t for t in listed if "::" in t], limit, rechecked, where)


def _picked(name: str, only: list[str]) -> bool:
    """Whether mutant `name` is among those --only names (all of them when it names none)."""
    return not only or any(text in name for text in only)


def equivalent() -> dict[str, str]:
    """Mutant name -> why it cannot change a result (one line each: NAME  reason)."""
    if not EQUIVALENT.exists():
        return {}
    lines = [line.split(None, 1) for line in EQUIVALENT.read_text().splitlines() if line.strip()
             and not line.startswith("#")]
    return {parts[0]: parts[1] if len(parts) > 1 else "" for parts in lines}


def interval(killed: int, tried: int) -> tuple[float, float]:
    """Wilson's 95 % interval of a proportion (a sample's kill rate)."""
    if tried == 0:
        return 0.0, 1.0
    z, p = 1.96, killed / tried
    centre = (p + z * z / (2 * tried)) / (1 + z * z / tried)
    half = z * math.sqrt(p * (1 - p) / tried + z * z / (4 * tried * tried)) / (1 + z * z / tried)
    return centre - half, centre + half


def report(sampled: bool) -> int:
    codes, known = results(), equivalent()
    rows = defaultdict(lambda: defaultdict(list))
    for name, code in codes.items():
        status = ("killed" if code in KILLED else "timeout" if code in TIMEOUT else "survived" if code in SURVIVED else
                  "no tests" if code in NO_TESTS else "not run" if code is None else "other")
        if status == "survived" and name in known:
            status = "equivalent"
        rows[module_of(name)][status].append(name)
    print(f"{'module':32} {'mutants':>7} {'tried':>6} {'killed':>6} {'timeout':>7} {'equiv':>5} {'survived':>8} "
          f"{'no test':>7} {'kill rate':>9}  95 % interval")
    worst = 1.0
    for module in MODULES:
        r = rows[module]
        total = sum(len(v) for v in r.values())
        killed, eq, timeout = len(r["killed"]) + len(r["timeout"]), len(r["equivalent"]), len(r["timeout"])
        tried = killed + eq + len(r["survived"]) + len(r["no tests"]) + len(r["other"])
        rate = killed / max(tried - eq, 1)
        low, high = interval(killed, tried - eq)
        worst = min(worst, rate)
        print(f"{module:32} {total:7d} {tried:6d} {killed:6d} {timeout:7d} {eq:5d} {len(r['survived']):8d} "
              f"{len(r['no tests']):7d} {rate:9.1%}  {low:.0%}-{high:.0%}")
    survivors = sorted(n for m in MODULES for n in rows[m]["survived"] + rows[m]["no tests"])
    if survivors:
        print("\nsurvived or reached by no test (kill them with a test, or list them in "
              f"{EQUIVALENT.relative_to(ROOT)} with the reason):")
        for name in survivors:
            print("  ", name)
    if sampled:
        print("\n(a random sample per module: the interval is the kill rate's 95 % range)")
    return 0 if worst >= 0.9 else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sample", type=int, default=0, help="mutants per module, chosen at random (0: all)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=None, help="mutmut's workers (default: every core)")
    parser.add_argument("--only", action="append", default=[], metavar="TEXT",
                        help="only mutants whose name holds TEXT (e.g. render.textured); repeatable")
    parser.add_argument("--report", action="store_true", help="print the last run's results only")
    parser.add_argument("--tests", action="append", default=[], metavar="PATH",
                        help="with --recheck: run these tests instead of the module's (the new ones)")
    parser.add_argument("--resume", action="store_true",
                        help="run the mutants the last run did not reach, in its copy (its code and tests)")
    parser.add_argument("--recheck", action="store_true",
                        help="run the last run's survivors against the current tests, then report")
    parser.add_argument("--with-slow", action="store_true",
                        help="with --recheck: the slow tests too, as CI runs them (the run itself uses the fast lane)")
    args = parser.parse_args()
    if args.recheck:
        recheck_timeouts(args.only)
        recheck_survivors(args.only, args.tests, slow=args.with_slow)
        return report(sampled=args.sample > 0)
    if args.report:
        return report(sampled=args.sample > 0)
    jobs = ["--max-children", str(args.jobs)] if args.jobs else []
    if not args.resume or not (WORK / "mutants").exists():
        copy_repository()
        shutil.rmtree(WORK / "mutants", ignore_errors=True)
        RECHECKED.unlink(missing_ok=True)
        # generate the mutants and the test-to-function map, running no mutant yet
        prepare = mutmut("run", *jobs, "no.such.mutant", capture_output=True, text=True)
        if not results():
            print(prepare.stdout[-3000:], prepare.stderr[-3000:])
            return 2
        if args.resume:  # a fresh copy (a new clone, a lost build/): go on from the stored verdicts
            print(f"{restore_store()} verdicts restored from {STORE.relative_to(ROOT)}", flush=True)
    names = sorted((n for n, code in results().items() if (not args.resume or code is None) and _picked(n, args.only)),
                   key=lambda n: (module_of(n) not in MODULES[:5], n))  # the kernels first
    if args.sample:
        by_module = defaultdict(list)
        for name in names:
            by_module[module_of(name)].append(name)
        rng = random.Random(args.seed)
        names = [n for m in MODULES for n in rng.sample(by_module[m], min(args.sample, len(by_module[m])))]
    for start in range(0, len(names), 500):  # mutmut takes the names on its command line
        run = subprocess.Popen([sys.executable, "-m", "mutmut", "run", *jobs, *names[start:start + 500]], cwd=WORK,
                               env=ENVIRONMENT)
        while True:  # the store follows the run every two minutes, so a lost session loses little
            try:
                run.wait(timeout=120)
                break
            except subprocess.TimeoutExpired:
                save_store()
        save_store()
    recheck_timeouts()
    return report(sampled=args.sample > 0)


if __name__ == "__main__":
    sys.exit(main())
