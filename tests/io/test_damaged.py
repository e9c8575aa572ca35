"""OpenEXR's fuzzer corpus (tests/data/openexr-images/Damaged): every damaged file is answered
with a clear error, never a crash, a hang or a traceback. The files are read in a child process,
so that a crash in a native library fails the test instead of killing the suite."""

import subprocess
import sys
from pathlib import Path

import pytest

from tests.common import PBRTOOL, fast_lane_keeps

DAMAGED = Path(__file__).resolve().parents[1] / "data" / "openexr-images" / "Damaged"
FILES = sorted(DAMAGED.glob("*.exr"))

READ_ALL = """
import sys
from pathlib import Path
from pbrtool.errors import PbrtoolError
from pbrtool.io.environments import read_environment
for path in sys.argv[1:]:
    print("reading", Path(path).name, flush=True)
    try:
        read_environment(Path(path))
        print("read", flush=True)
    except PbrtoolError as error:
        print("refused", str(error).splitlines()[0], flush=True)
"""


def test_the_corpus_is_there():
    assert len(FILES) == 170


def test_every_damaged_file_is_refused_with_a_message():
    process = subprocess.run([sys.executable, "-c", READ_ALL, *map(str, FILES)], capture_output=True, text=True,
                             timeout=120)
    assert process.returncode == 0, process.stdout[-2000:] + process.stderr[-2000:]  # a crash names the file last
    outcomes = [line for line in process.stdout.splitlines() if not line.startswith("reading")]
    assert len(outcomes) == len(FILES)
    for outcome, path in zip(outcomes, FILES, strict=True):
        assert outcome.startswith(f"refused {path}: "), outcome  # the message starts with the file
        assert len(outcome) > len(f"refused {path}: ") + 10


@pytest.mark.parametrize("index", fast_lane_keeps([0, 42, 99, 169]))
def test_the_command_line_refuses_them_without_a_traceback(tmp_path, index):
    for command in (["prefilter", str(FILES[index]), "--size", "8"], ["preview", "--env", str(FILES[index]),
                                                                        "--size", "16", "-o", "p.exr"]):
        process = subprocess.run([PBRTOOL, *command], capture_output=True, text=True, cwd=tmp_path, timeout=60)
        assert process.returncode == 1, process.stderr
        assert "Traceback" not in process.stderr and process.stderr.startswith("Error: "), process.stderr
