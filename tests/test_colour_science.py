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
