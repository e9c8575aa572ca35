import subprocess
import sys

import pytest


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
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["1", "True", "False", "True"]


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
