"""Locks on output folders (``filelock``): one process at a time trains into a folder, and one grid runner at a
time claims a trial.

The locks are ``flock`` locks on a hidden file beside the folder (:func:`lock_path`: ``.<folder>.train.lock``,
``.<folder>.grid.lock``), not in it, so that a run that is refused leaves the folder exactly as it was: the
operating system releases them when the process that holds them ends, however it ends, so a killed run leaves no
stale lock behind (a PID file can be stale, and is written only after the process started, so two runners could
both start the same trial). The lock files themselves stay (they are ignored by git).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from filelock import FileLock, Timeout

TRAIN_LOCK = "train"
"""Held by a training for the whole of its run (:func:`holding`, from :func:`trafficsmooth.rl.train.train`)."""
CLAIM_LOCK = "grid"
"""Held by a grid runner while the training it started into the folder runs."""


def lock_path(folder: str | os.PathLike, kind: str = TRAIN_LOCK) -> Path:
    """The file of the ``kind`` lock of ``folder``: ``.<name>.<kind>.lock`` beside it."""
    folder = Path(folder)
    return folder.parent / f".{folder.name}.{kind}.lock"


class FolderBusy(ValueError):
    """Another process holds the folder's lock (a ValueError: the command line prints it as one ``error:`` line
    and exits with status 2)."""


def try_hold(path: str | os.PathLike) -> FileLock | None:
    """The lock at ``path``, acquired without waiting, or None if another process (or another lock object of
    this one) holds it. The folder must exist. Release it with ``.release()``."""
    lock = FileLock(str(path), timeout=0, is_singleton=False)
    try:
        lock.acquire()
    except Timeout:
        return None
    return lock


def is_held(path: str | os.PathLike) -> bool:
    """Whether some process holds the lock at ``path`` now (False where the folder or the file does not exist)."""
    path = Path(path)
    if not path.parent.is_dir():
        return False
    lock = try_hold(path)
    if lock is None:
        return True
    lock.release()
    return False


@contextlib.contextmanager
def holding(folder: str | os.PathLike, kind: str = TRAIN_LOCK, what: str = "training into") -> Iterator[None]:
    """Hold ``folder``'s ``kind`` lock for the block (the folder's parent is created, the folder is not);
    :class:`FolderBusy` at once, naming the folder, if another process holds it."""
    path = lock_path(folder, kind)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = try_hold(path)
    if lock is None:
        raise FolderBusy(f"another process is {what} {folder} (it holds {path}); wait for it to end, or choose "
                         "another folder")
    try:
        yield
    finally:
        lock.release()
