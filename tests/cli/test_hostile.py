"""Hostile inputs: non-finite option values, outputs
that would replace inputs or each other, and Ctrl-C. Each is a real process with a timeout: exit
2 (or 130), a one-line message, no traceback, no input changed."""

from __future__ import annotations

import os
import signal
import stat
import subprocess
import time
from pathlib import Path

import pytest

from tests.common import MATERIALS, PBRTOOL, run_pbrtool, sha256

# each case starts one or more real processes: the module runs in CI, outside the fast lane
pytestmark = pytest.mark.slow


def pbrtool(*args, cwd: Path) -> subprocess.CompletedProcess:
    return run_pbrtool(*args, cwd=cwd, timeout=120)


@pytest.mark.parametrize("args", [
    ["--env-scale", "nan"], ["--env-scale", "inf"], ["--sun", "0,1,0", "--sun-lux", "nan"],
    ["--sun", "nan,nan,nan"], ["--sun", "inf,0,0"], ["--sun", "0,1,0", "--sun-kelvin", "nan"],
    ["--ev100", "nan"], ["--ev100", "1e308"], ["--aperture", "nan", "--shutter", "1", "--iso", "100"],
    ["--fov", "nan"], ["--grid", "roughness=nan"], ["--grid", "roughness=inf"],
])
def test_non_finite_preview_options_are_usage_errors(tmp_path, args):
    result = pbrtool("preview", "--size", "16", *args, cwd=tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert not list(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("args", [["prefilter", "IN", "--rotate", "nan"], ["plan", "IN", "--accuracy", "nan"]])
def test_non_finite_options_of_other_commands(tmp_path, args):
    (tmp_path / "in.json").write_text("{}")
    pbrtool("env", "white", "--width", "8", "-o", "w.exr", cwd=tmp_path)
    args = [{"prefilter": "w.exr", "plan": "in.json"}[args[0]] if a == "IN" else a for a in args]
    result = pbrtool(*args, cwd=tmp_path)
    assert result.returncode == 2 and "finite" in result.stderr


def test_outputs_never_replace_inputs_or_each_other(tmp_path):
    pbrtool("env", "sky", "--width", "32", "-o", "env.exr", cwd=tmp_path)
    pbrtool("prefilter", "env.exr", "--size", "8", "-o", "x_ibl.exr", "-q", cwd=tmp_path)
    (tmp_path / "f.json").write_text('{"roughness": 0.5}')
    before = {name: sha256(tmp_path / name) for name in ("env.exr", "x_ibl.exr", "f.json")}
    cases = [
        ["preview", "--env", "env.exr", "-o", "env.exr"],
        ["preview", "--env", "env.exr", "--png", "env.exr"],
        ["preview", "--ibl", "x_ibl.exr", "-o", "x_ibl.exr"],
        ["preview", "f.json", "-o", "f.json"],
        ["preview", "-o", "x.exr", "--png", "x.exr"],
        ["lint", "-o", "f.json", "f.json"],
        ["lint", "-o", "f.json", "."],
        ["prefilter", "env.exr", "-o", "same.exr", "--sh", "same.exr"],
        ["prefilter", "env.exr", "-o", "env.exr"],
    ]
    for case in cases:
        result = pbrtool(*case, "--size", "16", cwd=tmp_path) if case[0] != "lint" else pbrtool(*case, cwd=tmp_path)
        assert result.returncode == 2, (case, result.stderr)
        assert "Traceback" not in result.stderr and result.stderr.startswith(("Error", "Usage")), case
    assert before == {name: sha256(tmp_path / name) for name in before}
    assert not (tmp_path / "x.exr").exists() and not (tmp_path / "same.exr").exists()


def _default_interrupt() -> None:
    """Ctrl-C as at a terminal: a job started in the background of a script (as CI may start the
    tests) inherits SIGINT ignored, and Python then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _in_session(session: int) -> list[int]:
    """Live (not zombie) processes of a session, from /proc/PID/stat (field 6 is the session id)."""
    found = []
    for status in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = status.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == session and fields[0] != "Z":
            found.append(int(status.parent.name))
    return found


@pytest.mark.parametrize("signum, code, word", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "terminated")])
def test_a_signal_exits_with_its_code_and_leaves_no_temporary(tmp_path, signum, code, word):
    """Ctrl-C (130) and kill / a CI timeout (143): one line, no traceback, no file left behind, and
    no worker process left shading (the render runs in 2 workers, in a session of its own here).
    SIGINT's handler starts as at a terminal, whatever this test process inherited."""
    process = subprocess.Popen([PBRTOOL, "preview", MATERIALS / "gold.json", "--mode", "reference", "--samples",
                                "4096", "--size", "256", "--jobs", "2", "-q", "-o", "r.exr"], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                               preexec_fn=_default_interrupt)
    time.sleep(3)
    process.send_signal(signum)
    try:
        _, err = process.communicate(timeout=60)
    finally:
        time.sleep(0.5)
        left = _in_session(process.pid)
        if left:
            os.killpg(process.pid, signal.SIGKILL)  # do not leave them to slow the tests after this one
    assert process.returncode == code and "Traceback" not in err and word in err
    assert list(tmp_path.iterdir()) == []
    assert left == [], f"worker processes {left} outlived the command"


# special files, huge numbers, full disks ------------------------------------------------------

def test_devices_fifos_and_huge_files_are_refused_not_read_forever(tmp_path):
    os.mkfifo(tmp_path / "pipe.json")  # nobody writes to it: reading would block forever
    with open(tmp_path / "huge.json", "wb") as handle:
        handle.truncate(65 << 20)  # sparse: 65 MiB of zeros
    for name, why in (("/dev/zero", "not a regular file"), (str(tmp_path / "pipe.json"), "not a regular file"),
                      (str(tmp_path / "huge.json"), "larger than 64 MiB")):
        result = subprocess.run([PBRTOOL, "lint", name], capture_output=True, text=True, cwd=tmp_path, timeout=30)
        assert result.returncode == 1 and why in result.stderr and "Traceback" not in result.stderr, result.stderr


def test_a_five_thousand_digit_number_is_a_finding_not_a_traceback(tmp_path):
    (tmp_path / "big.json").write_text('{"name": "x", "baseColor": [0.5, 0.5, 0.5], "roughness": ' + "1" * 5000 + "}")
    result = pbrtool("lint", "big.json", cwd=tmp_path)
    assert result.returncode == 1 and "PBR100" in result.stdout and "5000 digits" in result.stdout
    assert "Traceback" not in result.stderr


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full")
def test_a_full_standard_output_is_an_error_with_a_message(tmp_path):
    with open("/dev/full", "w") as full:
        result = subprocess.run([PBRTOOL, "lint", str(MATERIALS)], stdout=full, stderr=subprocess.PIPE, text=True,
                                timeout=60)
    assert result.returncode == 1 and "cannot write the output" in result.stderr
    assert "Traceback" not in result.stderr


def limit_file_size(size: int):
    import resource

    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))


@pytest.mark.parametrize("args", [
    ["prefilter", "sky.exr", "--size", "32", "-o", "out.exr"],
    ["prefilter", "sky.exr", "--size", "128", "--format", "ktx", "-o", "k"],
    ["bake-dfg", "-o", "d.exr"],
    ["env", "sky", "--width", "512", "-o", "e.exr"],
    ["preview", "--env", "sky.exr", "--size", "64", "-o", "p.exr"],
])
def test_a_file_size_limit_is_an_error_not_a_hang(tmp_path, args):
    """Under `ulimit -f` OpenImageIO's EXR writer once hung after the failed write: the room is
    checked first. 60 kB holds none of these outputs."""
    assert pbrtool("env", "sky", "--width", "128", "-o", "sky.exr", "-q", cwd=tmp_path).returncode == 0
    before = set(os.listdir(tmp_path))
    result = subprocess.run([PBRTOOL, *args], cwd=tmp_path, capture_output=True, text=True, timeout=60,
                            preexec_fn=limit_file_size(60_000))
    assert result.returncode == 1, result.stderr
    assert result.stderr.startswith("Error: ") and "Traceback" not in result.stderr
    assert "file size limit" in result.stderr or "File too large" in result.stderr, result.stderr
    left = set(os.listdir(tmp_path)) - before
    assert not [name for name in left if name.startswith(".")], left  # no temporary left behind


SCENE_CASES = {
    "nul-environment": ({"environment": {"path": "a\u0000b.exr"}, "materials": [{}]}, "control character"),
    "nul-material": ({"environment": {"path": "white"}, "materials": ["m\u0000.json"]}, "control character"),
    "nul-output": ({"environment": {"path": "white"}, "materials": [{}], "output": "o\u0000ut"}, "control character"),
    "folder-environment": ({"environment": {"path": "folder"}, "materials": [{}]}, "is a folder"),
    "device-environment": ({"environment": {"path": "/dev/zero"}, "materials": [{}]}, "device"),
    "roughness-7": ({"environment": {"path": "white"}, "materials": [{"roughness": 7}]},
                    "/materials/0/roughness: Input should be less than or equal to 1"),
}


@pytest.mark.parametrize("case", list(SCENE_CASES))
@pytest.mark.parametrize("command", ["plan", "lint", "bake"])
def test_broken_scenes_are_one_line_errors_everywhere(tmp_path, case, command):
    import json

    document, words = SCENE_CASES[case]
    (tmp_path / "folder").mkdir()
    (tmp_path / "scene.json").write_text(json.dumps({"camera": {"size": 16}, "quality": "draft", **document}))
    result = run_pbrtool(command, "scene.json", cwd=tmp_path, timeout=60)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "Traceback" not in result.stderr and words in result.stdout + result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder", "scene.json"]  # nothing written


def test_a_second_bake_into_a_locked_output_folder_is_refused(tmp_path):
    """While one pbrtool holds the output folder (here: this test, as a bake would), another bake is an
    error naming it; afterwards bakes go through and leave no lock file behind."""
    import fcntl
    import json

    (tmp_path / "scene.json").write_text(json.dumps({"environment": {"path": "white"}, "materials": [{}],
                                                     "camera": {"size": 16}, "quality": "draft"}))
    (tmp_path / "out").mkdir()
    with open(tmp_path / "out" / ".pbrtool.lock", "w") as held:
        held.write("4242\n")
        held.flush()
        fcntl.flock(held, fcntl.LOCK_EX)
        blocked = run_pbrtool("bake", "scene.json", cwd=tmp_path, timeout=60)
        assert blocked.returncode == 1 and "another pbrtool (pid 4242)" in blocked.stderr, blocked.stderr
        assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".pbrtool.lock"]
    done = run_pbrtool("bake", "scene.json", cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "manifest.json").exists() and not (tmp_path / "out" / ".pbrtool.lock").exists()


def test_a_rerun_removes_the_temporaries_a_killed_run_left(tmp_path):
    """SIGKILL (or a power cut) during a write leaves .NAME.PID.XXXXXXXX.EXT beside the output; the next
    write of that output removes those whose process is gone, and nobody else's."""
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = [tmp_path / f".out.{dead.pid}.abcdefgh.exr", tmp_path / f".dfg.{dead.pid}.k2j4m9q1.exr"]
    alive = tmp_path / f".out.{os.getpid()}.abcdefgh.exr"  # a writer still running: this test
    other = tmp_path / f".notes.{dead.pid}.abcdefgh.txt"  # not a temporary of these outputs
    for path in [*stale, alive, other]:
        path.write_bytes(b"partial")
    assert pbrtool("env", "white", "--width", "32", "-o", "out.exr", "-q", cwd=tmp_path).returncode == 0
    assert pbrtool("bake-dfg", "--size", "8", "-o", "dfg.exr", "-q", cwd=tmp_path).returncode == 0
    assert not any(p.exists() for p in stale) and alive.exists() and other.exists()


def test_a_preview_too_big_for_memory_is_refused_before_rendering(tmp_path):
    values = ",".join(str(i / 100) for i in range(100))
    result = pbrtool("preview", "--grid", f"roughness={values}", "--size", "4096", "-o", "g.exr", cwd=tmp_path)
    assert result.returncode == 2 and "GiB" in result.stderr and "--size" in result.stderr, result.stderr
    assert "Traceback" not in result.stderr and list(tmp_path.iterdir()) == []


def special_outputs(tmp_path: Path) -> dict[str, Path]:
    """A FIFO, a folder and (as root) a character device like /dev/null, made inside the test folder."""
    made = {"fifo": tmp_path / "fifo.exr", "folder": tmp_path / "folder.exr"}
    os.mkfifo(made["fifo"])
    made["folder"].mkdir()
    if os.geteuid() == 0:
        made["device"] = tmp_path / "null.exr"
        os.mknod(made["device"], 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    return made


@pytest.mark.parametrize("command", [["bake-dfg", "--size", "8", "-o"], ["env", "white", "--width", "32", "-o"],
                                     ["preview", "--size", "16", "-o"], ["lint", "f.json", "-o"]])
def test_outputs_onto_devices_fifos_and_folders_are_refused_and_leave_them_be(tmp_path, command):
    (tmp_path / "f.json").write_text("{}")
    for kind, target in special_outputs(tmp_path).items():
        before = os.lstat(target)
        result = pbrtool(*command, target.name, cwd=tmp_path)
        assert result.returncode in (1, 2), (kind, result.stderr)
        assert "Traceback" not in result.stderr and result.stderr.startswith(("Error: ", "Usage: "))
        after = os.lstat(target)
        assert stat.S_IFMT(after.st_mode) == stat.S_IFMT(before.st_mode) and after.st_ino == before.st_ino, kind
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("damage", ["nested", "folder", "garbage"])
def test_a_damaged_manifest_means_a_full_rebake_or_a_clear_error(tmp_path, damage):
    import json

    (tmp_path / "s.json").write_text(json.dumps({"environment": {"path": "white"}, "materials": [{}],
                                                 "camera": {"size": 16}, "quality": "draft"}))
    assert pbrtool("bake", "-q", "s.json", cwd=tmp_path).returncode == 0
    manifest = tmp_path / "out" / "manifest.json"
    manifest.unlink()
    if damage == "nested":
        manifest.write_text("[" * 100_000 + "]" * 100_000)
    elif damage == "folder":
        manifest.mkdir()
    else:
        manifest.write_bytes(b"\xff\xfe{not json")
    for command in ("plan", "lint", "bake"):
        result = pbrtool(command, "s.json", cwd=tmp_path)
        assert "Traceback" not in result.stderr, (command, result.stderr)
        if damage == "folder" and command == "bake":
            assert result.returncode == 1 and "it is a folder" in result.stderr
        else:
            assert result.returncode == 0, (command, result.stderr)
    if damage != "folder":
        assert json.loads(manifest.read_text())["outputs"]  # rebuilt by the bake


def serve(reply: bytes | None) -> tuple[int, object]:
    """A localhost TCP server on a free port that sends `reply` to each connection (None: stays silent,
    as an HTTP server waiting for a request)."""
    import socket
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    held = []

    def accept():
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            held.append(connection)
            if reply is not None:
                connection.sendall(reply)

    threading.Thread(target=accept, daemon=True).start()
    return server.getsockname()[1], server


@pytest.mark.parametrize("peer, words", [("silent", "no Dask scheduler answered within 1 s"),
                                         ("ssh", "not a Dask scheduler"), ("closed", "cannot reach"),
                                         ("address", "not a scheduler address")])
def test_a_scheduler_that_is_not_dask_is_reported_quickly(tmp_path, peer, words):
    import json
    import socket

    (tmp_path / "s.json").write_text(json.dumps({"environment": {"path": "white"}, "materials": [{}]}))
    server = None
    if peer == "silent":
        port, server = serve(None)
    elif peer == "ssh":
        port, server = serve(b"SSH-2.0-OpenSSH_9.6\r\n" + b"\xff" * 64)
    else:
        with socket.create_server(("127.0.0.1", 0)) as probe:
            port = probe.getsockname()[1]  # closed again: nothing listens there
    address = "tcp://nowhere" if peer == "address" else f"tcp://127.0.0.1:{port}"
    start = time.perf_counter()
    result = run_pbrtool("bake", "s.json", "--scheduler", address, "--timeout", "1", cwd=tmp_path, timeout=60)
    assert time.perf_counter() - start < 20  # distributed alone waited 20 s (refused) to 400 s (HTTP)
    assert result.returncode == 1 and words in result.stderr and "Traceback" not in result.stderr, result.stderr
    if server is not None:
        server.close()


def test_running_out_of_memory_is_a_message_not_a_traceback(tmp_path):
    """Under ulimit -v (1.5 GiB here) a 6-sphere sheet of 4096 px (1.6 GB for its pixels alone) cannot be made."""
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (3 << 29, 3 << 29))

    result = subprocess.run([PBRTOOL, "preview", "--size", "4096", "--grid", "roughness=0,0.2,0.4,0.6,0.8,1", "-o",
                             "p.exr"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert result.returncode == 1, result.stderr
    assert "Error: out of memory" in result.stderr and "ulimit -v" in result.stderr
    assert "Traceback" not in result.stderr


def test_an_input_inside_the_output_folder_under_an_outputs_name_is_refused(tmp_path):
    """environment.path: out/environment_ibl.exr was overwritten by the bake that read it."""
    import json

    (tmp_path / "out").mkdir()
    assert pbrtool("env", "sky", "--width", "64", "-o", "out/environment_ibl.exr", "-q", cwd=tmp_path).returncode == 0
    before = sha256(tmp_path / "out" / "environment_ibl.exr")
    (tmp_path / "s.json").write_text(json.dumps({"environment": {"path": "out/environment_ibl.exr"},
                                                 "materials": [{}], "camera": {"size": 16}, "quality": "draft"}))
    for command in ("plan", "lint", "bake"):
        result = pbrtool(command, "s.json", cwd=tmp_path)
        assert result.returncode == 1 and "would be replaced" in result.stdout + result.stderr, command
        assert "Traceback" not in result.stderr
    assert sha256(tmp_path / "out" / "environment_ibl.exr") == before
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["environment_ibl.exr"]


def test_a_material_path_that_is_a_folder_is_one_line(tmp_path):
    import json

    (tmp_path / "matdir").mkdir()
    (tmp_path / "s.json").write_text(json.dumps({"environment": {"path": "white"}, "materials": ["matdir"]}))
    for command in ("plan", "lint"):
        result = pbrtool(command, "s.json", cwd=tmp_path)
        assert result.returncode == 1 and "it is a folder" in result.stdout + result.stderr, command
        assert "Traceback" not in result.stderr


@pytest.mark.parametrize("output", ["outfile", "outfile/sub"])
def test_an_output_folder_that_cannot_be_made_is_one_line(tmp_path, output):
    import json

    (tmp_path / "outfile").write_text("x")
    (tmp_path / "s.json").write_text(json.dumps({"environment": {"path": "white"}, "materials": [{}],
                                                 "camera": {"size": 16}, "quality": "draft", "output": output}))
    result = pbrtool("bake", "s.json", cwd=tmp_path)
    assert result.returncode == 1 and "cannot make the output folder" in result.stderr
    assert "Traceback" not in result.stderr and (tmp_path / "outfile").read_text() == "x"


def test_an_output_outside_the_scenes_folder_needs_allow_outside(tmp_path):
    import json

    (tmp_path / "shots").mkdir()
    (tmp_path / "shots" / "s.json").write_text(json.dumps({"environment": {"path": "white"}, "materials": [{}],
                                                           "camera": {"size": 16}, "quality": "draft",
                                                           "output": "../renders"}))
    for command in ("plan", "bake"):
        refused = pbrtool(command, "shots/s.json", cwd=tmp_path)
        assert refused.returncode == 1 and "--allow-outside" in refused.stderr and "Traceback" not in refused.stderr
    assert not (tmp_path / "renders").exists()
    assert pbrtool("bake", "-q", "--allow-outside", "shots/s.json", cwd=tmp_path).returncode == 0
    assert (tmp_path / "renders" / "manifest.json").exists()


@pytest.mark.parametrize("kind", ["ktx2", "ibl-folder"])
def test_a_cut_engine_file_given_to_preview_is_one_line(tmp_path, kind):
    """`preview --ibl` of a KTX 2 file or a Filament IBL folder whose KTX file was cut short: exit
    1, one line that names the file and says it is truncated, no traceback."""
    pbrtool("env", "sky", "--width", "32", "-o", "env.exr", cwd=tmp_path)
    fmt = ["--format", "ktx2", "-o", "cube.ktx2"] if kind == "ktx2" else ["--format", "ktx", "-o", "sky"]
    assert pbrtool("prefilter", "env.exr", "--size", "8", "-q", *fmt, cwd=tmp_path).returncode == 0
    damaged = tmp_path / "cube.ktx2" if kind == "ktx2" else tmp_path / "sky" / "sky_ibl.ktx"
    damaged.write_bytes(damaged.read_bytes()[:-10])
    given = "cube.ktx2" if kind == "ktx2" else "sky"
    result = pbrtool("preview", str(MATERIALS / "gold.json"), "--ibl", given, "--size", "16", "--no-png", "-q",
                     "-o", "p.exr", cwd=tmp_path)
    assert result.returncode == 1 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:") and "truncated" in lines[0]
    assert damaged.name in lines[0] and not (tmp_path / "p.exr").exists()
