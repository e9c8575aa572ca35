import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


def _printed(code: str) -> list[str]:
    """What a fresh interpreter running `code` prints, split into words (it must succeed)."""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


# a fresh process with the conversion helper, converting through pbrtool's sRGB decoding
WITH_HELPER = ("import sys\nimport numpy as np\nimport pbrtool.colour_science as c\n"
               "from pbrtool.material.color import srgb_to_linear\n"
               "c.start_helper()\n")


@pytest.mark.slow  # a real process
def test_no_warning_about_colour_sciences_optional_dependencies():
    """A plain install has neither SciPy nor Matplotlib: colour-science warns at import that
    their features are missing; pbrtool uses none of them and users should not see it."""
    code = ("import sys; sys.modules['scipy'] = None; sys.modules['matplotlib'] = None\n"
            "from pbrtool.colour_science import colour, start_import\n"
            "start_import(); print(colour().models.eotf_sRGB(0.5))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert abs(float(done.stdout) - ((0.5 + 0.055) / 1.055) ** 2.4) < 1e-12
    assert done.stderr == ""


def test_import_on_a_thread_gives_the_module():
    from pbrtool.colour_science import colour, start_import

    start_import()
    assert colour().models.eotf_inverse_sRGB(0.0) == 0.0


@pytest.mark.slow  # a real process
def test_start_import_starts_one_thread_and_says_while_it_imports():
    """A second start_import while the first imports starts no other thread; importing() is true
    until the import is done, then colour() is the imported package (a fresh interpreter)."""
    code = (
        "import sys, threading\n"
        "from pbrtool.colour_science import colour, importing, start_import\n"
        "start_import(); start_import()\n"
        "print(sum(t.name == 'import colour-science' for t in threading.enumerate()), importing())\n"
        "module = colour()\n"
        "import pbrtool.colour_science as c; c._THREAD.join(5)\n"
        "print(importing(), module is sys.modules['colour'])\n"
    )
    assert _printed(code) == ["1", "True", "False", "True"]


CONVERSIONS = (
    "import numpy as np\n"
    "from pbrtool.material.color import srgb_to_linear, linear_to_srgb\n"
    "from pbrtool.render.sun import sun_color\n"
    "from pbrtool.colour_science import colour, rec709_luminance_weights\n"
    "v = np.array([0.2, 0.5, 0.9])\n"
    "print(repr([srgb_to_linear(v).tolist(), linear_to_srgb(v).tolist(), sun_color(2500.0).tolist(),\n"
    "            rec709_luminance_weights().tolist(),\n"
    "            colour().RGB_to_RGB(v, 'Display P3', 'ITU-R BT.709').tolist()]))\n"
)


@pytest.mark.slow  # real processes
def test_colour_science_is_imported_without_scipy_and_converts_as_with_it():
    """pbrtool's colour() hides SciPy (installed with the test extra) from colour-science's
    import: SciPy is not imported by it, stays importable, and every conversion pbrtool makes
    is the same to the bit as with colour-science imported normally (SciPy and all)."""
    hidden = subprocess.run([sys.executable, "-c", CONVERSIONS + "import sys\nprint('scipy' in sys.modules)\n"
                             "import scipy.integrate\nprint(scipy.integrate.quad(lambda x: x, 0, 1)[0])\n"],
                            capture_output=True, text=True, timeout=120)
    normal = subprocess.run([sys.executable, "-c", "import scipy, colour\n" + CONVERSIONS],
                            capture_output=True, text=True, timeout=120)
    assert hidden.returncode == 0 and normal.returncode == 0, hidden.stderr + normal.stderr
    values, imported, integral = hidden.stdout.splitlines()
    assert values == normal.stdout.strip() and imported == "False" and float(integral) == 0.5


HELPER = (
    "import sys\n"
    "import numpy as np\n"
    "from pbrtool.colour_science import start_helper, helper_running\n"
    "def packages():\n"  # (defined before the fork: the helper can run it)
    "    return sorted({name.split('.')[1] for name in sys.modules if name.startswith('colour.')})\n"
    "print(start_helper(), helper_running())\n"
    "from pbrtool.material.color import srgb_to_linear, linear_to_srgb, to_rec709, colourspace_names\n"
    "from pbrtool.render.sun import sun_color\n"
    "import pbrtool.colour_science as c\n"
    "v = np.array([0.2, 0.5, 0.9])\n"
    "ramp = np.linspace(-0.1, 1.2, 27)\n"
    "def made():\n"  # every conversion pbrtool makes through the helper, over a range of inputs
    "    names = colourspace_names()\n"
    "    return [srgb_to_linear(ramp).tolist(), linear_to_srgb(ramp).tolist(),\n"
    "            [sun_color(k).tolist() for k in (1000.0, 1850.0, 2500.0, 5778.0, 6504.0, 40000.0)],\n"
    "            c.call(c._luminance_weights).tolist(), names,\n"
    "            [to_rec709(v, name, encoded) for name in names for encoded in (False, True)]]\n"
    "def failure():\n"
    "    try:\n"
    "        to_rec709(v, 'no such space')\n"
    "    except Exception as error:\n"
    "        return type(error).__name__, str(error)\n"
    "by_helper, helper_error = made(), failure()\n"
    "print('colour' in sys.modules)\n"
    "print(','.join(c.call(packages)))\n"
    "c.colour()\n"
    "print(made() == by_helper, failure() == helper_error, helper_error[0])\n"
    "print(len(by_helper[4]) > 30, 'plotting' in packages())\n"
)


@pytest.mark.slow  # a real process
def test_the_helper_converts_to_the_bit_as_this_process_would():
    """With the conversion helper running, a process converts colors without importing
    colour-science; the values (sRGB both ways, black bodies from 1000 K to 40000 K, every
    colourspace to Rec.709, linear and encoded; a bad colourspace's error) are those it makes
    itself with the whole package imported, though the helper imports only its colorimetry,
    RGB models and the utilities, algebra and adaptation they use (HELPER_SUBPACKAGES)."""
    printed = _printed(HELPER)
    assert printed[:3] == ["True", "True", "False"], printed
    helper_packages = set(printed[3].split(","))
    assert {"colorimetry", "models", "utilities"} <= helper_packages
    assert helper_packages.isdisjoint({"plotting", "appearance", "recovery", "notation", "quality", "io"})
    assert printed[4:] == ["True", "True", "ValueError", "True", "True"], printed


IN_THIS_PROCESS = (
    "import sys, threading\n"
    "import numpy as np\n"
    "import pbrtool.colour_science as c\n"
    "if sys.argv[1] == 'conversions':\n"
    "    c.import_conversions_only()\n"
    "c.start_import()\n"  # a thread imports meanwhile: the first conversion waits for it
    "from pbrtool.material.color import srgb_to_linear, linear_to_srgb, to_rec709, colourspace_names\n"
    "from pbrtool.render.sun import sun_color\n"
    "v = np.array([0.2, 0.5, 0.9])\n"
    "ramp = np.linspace(-0.1, 1.2, 27)\n"
    "first = srgb_to_linear(ramp).tolist()\n"
    "names = colourspace_names()\n"
    "print(repr([first, linear_to_srgb(ramp).tolist(),\n"
    "            [sun_color(k).tolist() for k in (1000.0, 1850.0, 2500.0, 5778.0, 6504.0, 40000.0)],\n"
    "            c.rec709_luminance_weights().tolist(), names,\n"
    "            [to_rec709(v, name, encoded) for name in names for encoded in (False, True)]]))\n"
    "print(','.join(sorted({name.split('.')[1] for name in sys.modules if name.startswith('colour.')})))\n"
)


@pytest.mark.slow  # real processes
def test_the_command_imports_only_the_conversions_and_converts_to_the_bit_as_the_whole_package():
    """After import_conversions_only() (the pbrtool command calls it), a process that converts
    itself (--jobs 1: no helper) imports colour-science's colorimetry, models and utilities only,
    on a thread that its first conversion waits for, and every conversion is the same to the bit
    as with the whole package (which a program importing pbrtool as a library gets)."""
    runs = {}
    for mode in ("conversions", "whole"):
        done = subprocess.run([sys.executable, "-c", IN_THIS_PROCESS, mode], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0, done.stderr
        runs[mode] = done.stdout.splitlines()
    assert runs["conversions"][0] == runs["whole"][0]
    partial, whole = set(runs["conversions"][1].split(",")), set(runs["whole"][1].split(","))
    assert {"colorimetry", "models", "utilities"} <= partial
    assert partial.isdisjoint({"plotting", "appearance", "recovery", "notation", "quality", "io"})
    assert {"plotting", "appearance", "io"} <= whole


PARTIAL = (
    "import sys\n"
    "import pbrtool.colour_science as c\n"
    "if len(sys.argv) > 1:\n"
    "    c.HELPER_SUBPACKAGES += (sys.argv[1],)\n"
    "module = c._conversions_only()\n"
    "print(hasattr(module, 'RGB_COLOURSPACES'), 'colour.plotting' in sys.modules, 'colour.appearance' in sys.modules)\n"
)


@pytest.mark.slow  # real processes
def test_the_whole_package_is_imported_where_the_partial_import_is_not_safe(tmp_path):
    """Without a settings file, only the subpackages (their names at the top, as the package's
    __init__ puts them there); with one (colour-science's __init__ reads it into the environment)
    or with a subpackage that fails to import, the whole package, as a plain import gives it."""
    home = tmp_path / "home"
    home.mkdir()
    env = dict(os.environ, HOME=str(home))

    def printed(*args):
        done = subprocess.run([sys.executable, "-c", PARTIAL, *args], capture_output=True, text=True, timeout=120,
                              env=env)
        assert done.returncode == 0, done.stderr
        return done.stdout.split()

    assert printed() == ["True", "False", "False"]
    assert printed("colour.no_such_subpackage") == ["True", "True", "True"]
    (home / ".colour-science").mkdir()
    (home / ".colour-science" / "colour-science.jenv").write_text('{"PBRTOOL_TEST_SETTING": "1"}')
    assert printed() == ["True", "True", "True"]


HELPER_LIMITS = (
    "import os, signal, sys, threading, time\n"
    "import numpy as np\n"
    "import pbrtool.colour_science as c\n"
    "from pbrtool.material.color import srgb_to_linear\n"
    "from pbrtool.workers import fork_pool\n"
    "blocker = threading.Thread(target=time.sleep, args=(0.5,)); blocker.start()\n"
    "print(c.start_helper())\n"  # another thread runs: no fork
    "blocker.join()\n"
    "print(c.start_helper())\n"
    "with fork_pool(1) as pool:\n"
    "    print(pool.apply(c.helper_running))\n"  # a worker forked later has no helper of its own
    "os.kill(c._HELPER[1], signal.SIGKILL); time.sleep(0.2)\n"
    "print(round(float(srgb_to_linear(np.array([0.5]))[0]), 6), c.helper_running(), 'colour' in sys.modules)\n"
)


@pytest.mark.slow  # a real process
def test_the_helper_is_not_forked_beside_threads_nor_used_by_workers_and_its_loss_is_survived():
    decoded = f"{((0.5 + 0.055) / 1.055) ** 2.4:.6f}"
    assert _printed(HELPER_LIMITS) == ["False", "True", "False", decoded, "False", "True"]


@pytest.mark.slow  # a real process
def test_large_arguments_are_converted_in_this_process():
    code = (WITH_HELPER + "c.HELPER_MOST_BYTES = 16\n"
            "srgb_to_linear(np.array([0.5])); print('colour' in sys.modules)\n"
            "srgb_to_linear(np.zeros(3)); print('colour' in sys.modules)\n")
    assert _printed(code) == ["False", "True"]


@pytest.mark.slow  # real processes
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl(PR_SET_PDEATHSIG) is Linux's")
def test_the_helper_dies_with_a_parent_killed_outright(tmp_path):
    """A command killed by SIGKILL runs no exit handler, and a worker it forked keeps the helper's
    pipe open (no end of file for it to see): the helper goes with the command all the same."""
    pids = tmp_path / "pids"
    code = ("import os, signal, sys, time\nimport pbrtool.colour_science as c\n"
            "c.start_helper()\nworker = os.fork()\n"
            "if worker == 0:\n    time.sleep(60); os._exit(0)\n"
            "open(sys.argv[1], 'w').write(f'{c._HELPER[1]} {worker}')\nos.kill(os.getpid(), signal.SIGKILL)\n")
    subprocess.run([sys.executable, "-c", code, str(pids)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   timeout=120)
    helper, worker = map(int, pids.read_text().split())
    try:
        time.sleep(2)  # the helper has imported colour-science by now, and waits on its pipe
        assert _ended(helper, within=10.0), "the helper outlived its parent by 10 s"
    finally:
        for pid in (worker, helper):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _ended(pid: int, within: float) -> bool:
    """Whether process `pid` is gone, or a zombie, within `within` seconds (Linux's /proc)."""
    status = Path(f"/proc/{pid}/status")
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        try:
            state = next(line for line in status.read_text().splitlines() if line.startswith("State:"))
        except (OSError, StopIteration):
            return True
        if "Z" in state.split()[1]:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.slow  # a real process
def test_the_helper_moves_arrays_larger_than_a_pipe_holds():
    """An 8 MB array goes to the helper and back in many pipe reads, to the bit."""
    code = (WITH_HELPER + "x = np.linspace(0.0, 1.0, 1 << 20)\n"
            "got = srgb_to_linear(x); print('colour' in sys.modules)\n"
            "print(np.array_equal(got, c.colour().models.eotf_sRGB(x)))\n")
    assert _printed(code) == ["False", "True"]
