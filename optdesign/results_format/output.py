"""Output folders: replaced only when optdesign wrote them, written by one process at a time.

Every command that writes a folder (``run``, ``sweep``, ``collide``, ``simulate``,
``export``, ``bench study --keep``) claims it with :func:`claim_output` before it deletes
or writes anything:

* the folder is not an existing file or a symbolic link, not the current folder or one of
  its ancestors, and not the home, repository or package folder or one of their ancestors;
* an existing non-empty folder is one optdesign wrote (:func:`is_own`), else the claim
  fails, with ``force`` too (a folder of records ``optdesign collide`` reads and writes its
  reports beside may be any, while none of its reports is there);
* without ``force``, an existing folder that is replaced as a whole (``whole=True``: a
  study's results) or any of the named ``outputs`` the command writes into it is kept and
  the claim fails;
* the claim holds an exclusive lock (``fcntl.flock``) on ``<folder>.lock`` beside the
  folder, with the writer's PID inside, so that a second writer fails at once; the kernel
  releases the lock when the process ends, so a lock file left by a process that died is
  taken over (:attr:`Claim.taken_over`). The lock file is removed when the claim ends.

Every refusal is an :class:`~optdesign.errors.OutputError` (one line, exit status 2).
:func:`plain_name` is the rule for names that become file names (study, robot).
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

from optdesign.errors import ConfigError, OutputError
from optdesign.results_format.provenance import FILE as PROVENANCE

#: The checkpoint folder of an interrupted study, inside ``<out>.partial``.
CHECKPOINTS = ".checkpoints"

#: Sets of names only optdesign writes together: a folder holding every name (a glob
#: pattern) of one set is the tool's own. ``provenance.json`` is in every folder the tool
#: writes; the other sets are the files a command always writes, for folders without one.
OWN_SIGNATURES: tuple[tuple[str, ...], ...] = (
    (PROVENANCE,),
    ("study.toml", "summary.json"),  # a study's results
    ("metrics.json", "report.md", "trajectory.npz"),  # a control scenario's
    ("configurations.json", "meshes", "*.urdf"),  # an exported design
    ("collisions.json", "collisions.md"),  # a collision verification
    (CHECKPOINTS,),  # an interrupted study's ``<out>.partial``
)

_PACKAGE = Path(__file__).resolve().parents[1]
_REPOSITORY = _PACKAGE.parent


def is_own(folder: str | Path) -> bool:
    """Whether ``folder`` holds every name of one of :data:`OWN_SIGNATURES`."""
    folder = Path(folder)
    return any(all(next(folder.glob(name), None) is not None for name in signature)
               for signature in OWN_SIGNATURES)


def _protected(folder: Path, whole: bool) -> str | None:
    """Why ``folder`` (resolved) may never be written as an output folder, or None."""
    try:
        cwd = Path.cwd().resolve()
    except OSError:  # the current folder was removed: nothing below it to protect
        cwd = None
    if cwd is not None and (folder in cwd.parents or (whole and folder == cwd)):
        return "the current folder or one of its ancestors"
    try:
        home = [("the home folder", Path.home())]
    except RuntimeError:  # no home folder known
        home = []
    for what, p in home + [("the repository folder", _REPOSITORY),
                           ("the package folder", _PACKAGE)]:
        p = p.resolve()
        if folder == p or folder in p.parents:
            return f"{what} or one of its ancestors"
    return None


def check_output(folder: str | Path, *, force: bool = False, whole: bool = True,
                 outputs: Sequence[str] = (), beside_input: bool = False) -> Path:
    """Refuse to write ``folder`` unless the rules of the module docstring allow it.

    Args:
        folder: The output folder.
        force: Replace what the tool wrote there before.
        whole: The folder is replaced as a whole (else files are written into it).
        outputs: Names (glob patterns) the command writes into the folder; with
            ``whole=False`` one that exists is replaced only with ``force``.
        beside_input: The folder holds the command's input (``optdesign collide`` writes
            its reports beside the records it reads): it need not be the tool's own while
            none of ``outputs`` is there (``whole=False``).

    Returns:
        ``folder`` as a path.

    Raises:
        OutputError: The folder may not be written (the message says why).
    """
    p = Path(folder)
    if whole and p.is_symlink():
        raise OutputError(f"{p}: a symbolic link; name the folder it points to")
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: an existing file, not a folder; name a folder")
    why = _protected(p.resolve(), whole)
    if why is not None:
        raise OutputError(f"{p}: {why}, never an output folder; name a folder of its own")
    if not p.is_dir() or next(p.iterdir(), None) is None:
        return p
    there = [name for name in outputs if next(p.glob(name), None) is not None]
    if beside_input and not whole and not there:
        return p
    if not is_own(p):
        raise OutputError(f"{p} holds files optdesign did not write (no {PROVENANCE}); "
                          "it is never replaced, with --force neither: name another folder")
    if force:
        return p
    if whole:
        raise OutputError(f"{p} already holds results; pass --force to replace them")
    if there:
        raise OutputError(f"{p} already holds {there[0]}; pass --force to replace it")
    return p


def lock_path(folder: str | Path) -> Path:
    """The lock file of an output folder: ``<folder>.lock`` beside it."""
    p = Path(folder).absolute()
    return p.with_name(p.name + ".lock")


@dataclass
class Claim:
    """A claimed output folder (:func:`claim_output`).

    Attributes:
        folder: The folder.
        taken_over: The PID written in a lock file left by a process that ended, or None.
        scratch: The scratch folder (:func:`scratch_folder`) when one was asked for.
    """

    folder: Path
    taken_over: int | None = None
    scratch: Path | None = None


def _holder(fd: int) -> int | None:
    """The PID written in an open lock file, or None."""
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 64).decode(errors="replace").strip()
    return int(text) if text.isdigit() else None


@contextmanager
def output_lock(folder: str | Path) -> Iterator[Claim]:
    """Hold the exclusive lock of ``folder`` (:func:`lock_path`) while the block runs.

    Raises:
        OutputError: Another process holds it (its PID in the message), or the lock file
            cannot be made.
    """
    import fcntl

    lock = lock_path(folder)
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot make its parent folder ({exc.strerror})") from None
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise OutputError(f"{lock}: cannot make the lock file ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder(fd)
            os.close(fd)
            raise OutputError(
                f"{folder} is being written by another optdesign process (PID {pid}, lock "
                f"{lock}); wait for it to end or name another folder") from None
        try:  # the file may have been removed by the holder that just released it
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    claim = Claim(Path(folder), _holder(fd))
    os.ftruncate(fd, 0)
    os.lseek(fd, 0, os.SEEK_SET)
    os.write(fd, f"{os.getpid()}\n".encode())
    try:
        yield claim
    finally:
        try:
            os.unlink(lock)
        except FileNotFoundError:
            pass
        os.close(fd)


def scratch_folder(folder: str | Path) -> Path:
    """``<folder>.partial``: where a folder is written before it is moved to ``folder``."""
    folder = Path(folder)
    return folder.with_name(folder.name + ".partial")


@contextmanager
def claim_output(folder: str | Path, *, force: bool = False, whole: bool = True,
                 outputs: Sequence[str] = (), beside_input: bool = False,
                 scratch: bool = False) -> Iterator[Claim]:
    """Check ``folder`` (:func:`check_output`) and hold its lock (:func:`output_lock`).

    Args:
        folder: The output folder.
        force: Replace what the tool wrote there before.
        whole: The folder is replaced as a whole (else files are written into it).
        outputs: Names the command writes into the folder (``whole=False``).
        beside_input: The folder holds the command's input (:func:`check_output`).
        scratch: The folder is written into :func:`scratch_folder` first and moved to
            ``folder`` at the end: that one must be the tool's own too, or empty; the same
            lock covers it (:attr:`Claim.scratch`).

    Raises:
        OutputError: The folder may not be written, or another process is writing it.
    """
    def check() -> Path | None:
        check_output(folder, force=force, whole=whole, outputs=outputs,
                     beside_input=beside_input)
        return check_output(scratch_folder(folder), force=True) if scratch else None

    check()  # before the lock file is made beside it
    with output_lock(folder) as claim:
        claim.scratch = check()  # the folder may have changed before the lock was taken
        yield claim


def replace_folder(source: str | Path, folder: str | Path, *, copy: bool = False) -> Path:
    """Move (or copy) the finished ``source`` to ``folder``, replacing the tool's own folder.

    The folder is checked again (:func:`check_output` with ``force``) just before it is
    removed, so that what appeared there meanwhile is never deleted.
    """
    folder = check_output(folder, force=True)
    if folder.exists():
        shutil.rmtree(folder)
    if copy:
        shutil.copytree(source, folder)
    else:
        Path(source).rename(folder)
    return folder


def plain_name(name: str, path: str | Path, key: str, what: str = "name") -> str:
    """``name`` if it is a plain name (a file name of its own folder), else ConfigError.

    A plain name is not empty, not ``.`` or ``..``, and holds no path separator and no NUL:
    a file named after it stays in its folder.
    """
    if (not isinstance(name, str) or name in ("", ".", "..") or "/" in name or "\\" in name
            or "\0" in name):
        raise ConfigError(path, key, f"a plain {what} (no '/', not '..')", repr(name))
    return name


def contained_path(text: str, path: str | Path, key: str, what: str = "path") -> str:
    """``text`` if it has no ``..`` part (it cannot climb out of its folder), else ConfigError."""
    if not isinstance(text, str) or ".." in Path(text.replace("\\", "/")).parts or "\0" in text:
        raise ConfigError(path, key, f"a {what} without '..' parts", repr(text))
    return text
