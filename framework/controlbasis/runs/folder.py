"""Run folders: one run at a time, and nothing removed that a run did not write.

A run holds an exclusive lock on its ``--out`` while it runs (:func:`locked`): a second
run, or a ``--resume`` of the running one, is refused at once. What a run removes of an
earlier run in the same folder is only what runs write there (:func:`clear_checkpoints`):
the task results ``checkpoints/<phase>/<i>.json`` and ``.npz``, ``tasks.json`` and the
temporary files of interrupted atomic writes; every other file stays, and a symbolic link
is never followed out of the folder. A folder that holds files but no run record is not a
run folder: a run refuses it unless told ``force`` (and then removes nothing of it).
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path

from ..errors import ControlBasisError

try:
    import fcntl
except ImportError:  # not POSIX: runs are not locked
    fcntl = None  # type: ignore[assignment]

LOCK = ".controlbasis.lock"
_TASK_FILE = re.compile(r"(\d+\.(json|npz)|tasks\.json|\..+\.tmp)")


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the exclusive lock of the run folder *out* (which exists) for the ``with`` block;
    a folder another process holds is a ControlBasisError naming that process."""
    path = out / LOCK
    if path.is_symlink():
        raise ControlBasisError(f"{path}: is a symbolic link; remove it (a run locks its folder with this file)")
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
    except OSError as exc:
        raise ControlBasisError(f"{out}: cannot lock the run folder: {exc.strerror or exc}") from None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "another process"
                raise ControlBasisError(f"{out}: another run is writing into this folder (pid {holder}); wait for "
                                        "it to end, or run into another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        yield
    finally:
        os.close(fd)


def refuse_links(out: Path, *parts: str) -> Path:
    """``out/parts...``, refusing a symbolic link on the way (a run never writes or removes
    through one: its target may be anywhere)."""
    path = out
    for part in parts:
        path = path / part
        if path.is_symlink():
            raise ControlBasisError(f"{path}: is a symbolic link; a run keeps its files inside --out "
                                    f"({out}): remove the link")
    return path


def clear_task_folder(folder: Path) -> None:
    """Remove the task results a run wrote in *folder* (one phase's), then the folder if
    nothing else is left in it. Other files, folders and links stay."""
    if folder.is_symlink() or not folder.is_dir():
        return
    for path in folder.iterdir():
        if _TASK_FILE.fullmatch(path.name) and path.is_file() and not path.is_symlink():
            path.unlink()
    with contextlib.suppress(OSError):
        folder.rmdir()


def clear_checkpoints(checkpoints: Path) -> None:
    """:func:`clear_task_folder` on every phase folder of *checkpoints*, then *checkpoints*
    itself if it is left empty."""
    if checkpoints.is_symlink() or not checkpoints.is_dir():
        return
    for phase in checkpoints.iterdir():
        clear_task_folder(phase)
    with contextlib.suppress(OSError):
        checkpoints.rmdir()


def out_argument(text: str) -> Path:
    """The ``--out`` of a command line: a folder path, never empty (an empty path would be
    the working folder, written into without being named)."""
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path; name the output folder")
    return Path(text)


def is_unclaimed(out: Path, record: str) -> bool:
    """Whether *out* holds files but no run record *record*: not a folder runs made."""
    return not (out / record).exists() and any(p.name != LOCK for p in out.iterdir())
