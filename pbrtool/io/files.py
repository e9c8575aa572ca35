"""Plain file access: reading inputs, collecting material files, atomic writes."""

from __future__ import annotations

import errno
import fcntl
import hashlib
import os
import re
import resource
import shutil
import stat
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from pbrtool.errors import OutputError, UsageError

__all__ = ["read_input", "check_output_folder", "collect_json_files",
           "gitignore_spec", "Collected", "atomic_path", "write_text_atomic",
           "output_errors", "ensure_room", "folder_lock", "LOCK_NAME", "content_hash", "inputs_record"]


LINTED_SUFFIXES = (".json", ".gltf", ".glb")  # what lint finds in folders
MAX_INPUT_BYTES = 64 << 20  # a material or scene file; no real one comes near


def read_input(path: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file, or of standard input for '-', at most `limit` of them: a
    device, FIFO or socket named as a file (/dev/zero) would never end. OSError otherwise, with
    strerror saying why."""
    if path == "-":
        if sys.stdin is None or sys.stdin.closed:
            raise OSError(errno.EBADF, "standard input is closed")
        data = sys.stdin.buffer.read(limit + 1)
    else:
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            if not os.access(path, os.R_OK | os.X_OK):
                raise OSError(errno.EACCES, "it is a folder that cannot be listed (permission denied), so its "
                                            "files were not linted")
            raise OSError(errno.EISDIR, "it is a folder, not a file; name a JSON file")
        if not stat.S_ISREG(mode):
            raise OSError(errno.EINVAL, "it is not a regular file (a device, FIFO or socket); name a JSON file")
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    if len(data) > limit:
        raise OSError(errno.EFBIG, f"it is larger than {limit >> 20} MiB, far more than a material or scene")
    return data


def gitignore_spec(lines):
    """A pathspec GitIgnoreSpec of `lines`: pathspec is imported only where folders are walked or
    patterns matched, so that linting one file does not pay for it."""
    import pathspec  # lazy: only folders and --exclude need it

    return pathspec.GitIgnoreSpec.from_lines(lines)


@dataclass(frozen=True)
class Collected:
    path: str
    from_folder: bool  # found by expanding a folder (as opposed to named on the command line)


def _repository_root(folder: Path) -> Path:
    """The nearest folder at or above `folder` holding .git, else `folder` itself."""
    for candidate in (folder, *folder.parents):
        if (candidate / ".git").exists():
            return candidate
    return folder


class _GitIgnore:
    """The .gitignore files from a repository's root down to each folder (git's semantics: a
    deeper file's patterns decide over a shallower one's; an ignored folder hides its contents)."""

    def __init__(self, top: Path):
        self.top = top.resolve()
        self._specs: dict = {}  # folder -> pathspec.GitIgnoreSpec or None

    def _spec(self, folder: Path):
        if folder not in self._specs:
            try:
                lines = (folder / ".gitignore").read_text(encoding="utf-8", errors="replace").splitlines()
            except OSError:
                lines = None
            self._specs[folder] = gitignore_spec(lines) if lines else None
        return self._specs[folder]

    def ignored(self, path: Path, is_dir: bool) -> bool:
        path = path.resolve()
        try:
            parts = path.relative_to(self.top).parts
        except ValueError:
            return False
        verdict, folder = False, self.top
        for depth in range(len(parts)):  # the folders from the top down to the path's own
            spec = self._spec(folder)
            if spec is not None:
                include = spec.check_file("/".join(parts[depth:]) + ("/" if is_dir else "")).include
                if include is not None:
                    verdict = include
            folder = folder / parts[depth]
        return verdict


def _walk(folder: Path, gitignore: _GitIgnore | None, exclude) -> list[Path]:
    found = []
    try:
        entries = sorted(folder.iterdir())
    except OSError:  # unreadable: reported as a file that cannot be read, not skipped in silence
        return [folder]
    for entry in entries:
        if entry.name == ".git":
            continue
        is_dir = entry.is_dir()
        relative = entry.relative_to(exclude[1]).as_posix() + ("/" if is_dir else "") if exclude else None
        if exclude and exclude[0].match_file(relative):
            continue
        if gitignore is not None and gitignore.ignored(entry, is_dir):
            continue
        if is_dir:
            found.extend(_walk(entry, gitignore, exclude))
        elif entry.suffix.lower() in LINTED_SUFFIXES and entry.is_file():
            found.append(entry)
    return found


def collect_json_files(paths: list[str], exclude: tuple[str, ...] = (),
                       respect_gitignore: bool = True) -> list[Collected]:
    """Files as given, folders expanded to their `*.json`, `*.gltf` and `*.glb` files (recursively, sorted), leaving
    out what `exclude` (gitignore-style patterns, relative to each folder given) and, with
    `respect_gitignore`, the .gitignore files of the folder's repository leave out."""
    found: list[Collected] = []
    for path in paths:
        if path != "-" and Path(path).is_dir():
            folder = Path(path)
            gitignore = _GitIgnore(_repository_root(folder.resolve())) if respect_gitignore else None
            spec = (gitignore_spec(exclude), folder) if exclude else None
            found.extend(Collected(str(p), True) for p in _walk(folder, gitignore, spec))
        else:
            found.append(Collected(path, False))
    return found


@contextmanager
def atomic_path(target: Path):
    """Yield a temporary path beside `target`; on success rename it over `target`, else delete it.

    The temporary name keeps the target's extension, so writers that pick a format by extension
    (OpenImageIO) still work, and carries the writer's pid (.NAME.PID.XXXXXXXX.EXT): temporaries of
    `target` left by a process that no longer runs (killed with SIGKILL, a power cut) are removed first.
    """
    target = Path(target)
    directory = target.parent if str(target.parent) else Path(".")
    _refuse_special(target)
    remove_stale_temporaries(target)
    handle, temporary = tempfile.mkstemp(prefix=f".{target.stem}.{os.getpid()}.", suffix=target.suffix,
                                         dir=directory)
    os.close(handle)
    try:
        yield Path(temporary)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp makes 0600; outputs get the usual mode
        os.replace(temporary, target)
    except BaseException:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        raise


def check_output_folder(target: Path, option: str = "-o") -> None:
    """UsageError, before any work, when the folder an output file goes in does not exist."""
    folder = Path(target).parent if str(Path(target).parent) else Path(".")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise UsageError(f"{target}: the folder {folder} {what}; create it first (mkdir -p {folder})", option=option)


LOCK_NAME = ".pbrtool.lock"


@contextmanager
def folder_lock(folder: Path):
    """Hold `folder`'s lock while writing into it: a second pbrtool writing the same folder is
    refused (OutputError naming the holder's pid) instead of both replacing each other's files.
    The lock is an flock on FOLDER/.pbrtool.lock, so it is released when its holder exits, however
    it exits; the file is removed by the holder when done."""
    folder = Path(folder)
    path = folder / LOCK_NAME
    while True:
        handle = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(handle, 32, 0).decode("ascii", "replace").strip() or "unknown"
            os.close(handle)
            raise OutputError(f"{folder}: another pbrtool (pid {holder}) is writing into this folder; wait for it "
                              "to finish, or give this run another output folder") from None
        try:
            same = os.stat(path).st_ino == os.fstat(handle).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(handle)  # the holder removed the file as we opened it: lock the new one
    try:
        os.ftruncate(handle, 0)
        os.pwrite(handle, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass
        os.close(handle)


def ensure_room(target: Path, size: int) -> None:
    """Refuse, before writing, an output of about `size` bytes that the file-size limit (ulimit -f)
    or the free space of its filesystem cannot hold. OpenImageIO's EXR writer does not recover from a
    write that fails half-way (it hangs), so the check comes first; `size` is an upper bound (the
    uncompressed pixels plus headers)."""
    target = Path(target)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    except (OSError, ValueError):
        limit = resource.RLIM_INFINITY
    if limit != resource.RLIM_INFINITY and size > limit:
        raise OutputError(f"{target}: cannot write: about {_megabytes(size)} needed, but the file size limit is "
                          f"{_megabytes(limit)} (ulimit -f); raise the limit or write a smaller output")
    try:
        free = shutil.disk_usage(directory).free
    except OSError:
        return  # the write itself will say what is wrong with the folder
    if size > free:
        raise OutputError(f"{target}: cannot write: about {_megabytes(size)} needed, {_megabytes(free)} free on its "
                          "filesystem; free some space or write elsewhere")


def _megabytes(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 1e5 else f"{size} bytes"


def _refuse_special(target: Path) -> None:
    """An output path that names a folder, device, FIFO or socket is refused: renaming a finished
    file over it would replace a device node (as root, /dev/null) or fail half-way."""
    try:
        mode = os.stat(target).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return
    except OSError:
        return  # the write will say what is wrong
    if stat.S_ISREG(mode):
        return
    what = "a folder" if stat.S_ISDIR(mode) else "a device, FIFO or socket"
    raise OutputError(f"{target}: cannot write: it is {what}, not a file; give a file name for the output")


def remove_stale_temporaries(target: Path) -> list[Path]:
    """Delete the temporaries of `target` (see atomic_path) whose writer has exited; return them."""
    target = Path(target)
    directory = target.parent if str(target.parent) else Path(".")
    pattern = re.compile(rf"\.{re.escape(target.stem)}\.(\d+)\.[A-Za-z0-9_]{{8}}{re.escape(target.suffix)}")
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        match = pattern.fullmatch(name)
        if match is None or _running(int(match.group(1))):
            continue
        try:
            os.unlink(directory / name)
            removed.append(directory / name)
        except OSError:
            pass
    return removed


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # someone else's process, or not a pid we can ask about: leave its file alone
    return True


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(target: Path, text: str) -> None:
    with atomic_path(target) as temporary:
        temporary.write_text(text, encoding="utf-8")


@contextmanager
def output_errors():
    """Turn an OSError while writing outputs into an OutputError that names the file."""
    try:
        yield
    except OutputError:
        raise
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        raise OutputError(f"{where}cannot write: {error.strerror or error}") from None


def content_hash(path: Path) -> str:
    """sha256 of a file's bytes (of a folder: of its files' names and hashes, sorted)."""
    path = Path(path)
    digest = hashlib.sha256()
    if path.is_dir():
        for child in sorted(p for p in path.rglob("*") if p.is_file()):
            digest.update(f"{child.relative_to(path).as_posix()} {content_hash(child)}\n".encode())
        return digest.hexdigest()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def inputs_record(inputs: list[tuple]) -> str:
    """The `pbrtool:inputs` attribute: one line "role name sha256" per input, from (role, path)
    or (role, name, path) entries, the name as the user wrote it ('-' and presets without a hash)."""
    lines = []
    for role, *where in inputs:
        name, path = (where[0], where[-1])
        if str(path) != "-" and Path(path).exists():
            lines.append(f"{role} {name} sha256:{content_hash(Path(path))}")
        else:
            lines.append(f"{role} {name}")
    return "\n".join(lines)
