"""Locks on output folders (``filelock``): one process at a time trains into a folder, and one grid runner at a
time claims a trial.

The locks are ``flock`` locks on a file inside the folder (:data:`TRAIN_LOCK`, :data:`CLAIM_LOCK`): the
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

TRAIN_LOCK = "train.lock"
"""Held by a training for the whole of its run (:func:`holding`, from :func:`trafficsmooth.rl.train.train`)."""
CLAIM_LOCK = "grid.lock"
"""Held by a grid runner while the training it started into the folder runs."""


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
def holding(folder: str | os.PathLike, name: str = TRAIN_LOCK, what: str = "training into") -> Iterator[None]:
    """Hold ``folder/name`` for the block (the folder is created); :class:`FolderBusy` at once, naming the
    folder, if another process holds it."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lock = try_hold(folder / name)
    if lock is None:
        raise FolderBusy(f"another process is {what} {folder} (it holds {folder / name}); wait for it to end, "
                         "or choose another folder")
    try:
        yield
    finally:
        lock.release()
