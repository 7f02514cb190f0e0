"""One writer per dataset: an exclusive lock file beside the dataset folder.

``<root>/.<name>.lock`` is created with ``O_CREAT | O_EXCL`` (atomic on POSIX, also on NFS
v3+) and holds the writer's host, PID and start time as JSON. A second writer is refused
with a message naming the holder; a lock left by a dead process on this host is taken
over (logged). The lock sits beside the folder, not in it, so that an overwrite can build
the new dataset next to the old one and swap them under the same lock.
"""

from __future__ import annotations

import errno
import json
import logging
import os
import socket
import time
from pathlib import Path

from pipeline.config.checks import CommandFailed

__all__ = ["DatasetLocked", "lock_path", "read_lock", "is_locked", "held_by_me", "dataset_lock"]

log = logging.getLogger(__name__)


class DatasetLocked(CommandFailed):
    """Another live process writes this dataset."""


def lock_path(folder: str | os.PathLike) -> Path:
    """``<root>/.<name>.lock`` for the dataset folder ``<root>/<name>``."""
    folder = Path(folder)
    return folder.parent / f".{folder.name}.lock"


def read_lock(folder: str | os.PathLike) -> dict | None:
    """The holder of the dataset's lock (host, pid, started), or None when unlocked."""
    try:
        return json.loads(lock_path(folder).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError):
        return {"host": "?", "pid": -1, "started": "?"}  # being written this instant, or garbage


def _alive(holder: dict) -> bool:
    """False only when the holder is on this host and its process is gone."""
    if holder.get("host") != socket.gethostname():
        return True  # another machine: we cannot tell, assume alive
    pid = int(holder.get("pid", -1))
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _mine(holder: dict) -> bool:
    return holder.get("host") == socket.gethostname() and int(holder.get("pid", -1)) == os.getpid()


def held_by_me(folder: str | os.PathLike) -> bool:
    """True when this process holds the dataset's lock (the writer reading its own work)."""
    holder = read_lock(folder)
    return holder is not None and _mine(holder)


def is_locked(folder: str | os.PathLike) -> bool:
    """True while a live writer other than this process holds the dataset's lock."""
    holder = read_lock(folder)
    return holder is not None and _alive(holder) and not _mine(holder)


class dataset_lock:
    """Context manager holding the exclusive lock of a dataset folder."""

    def __init__(self, folder: str | os.PathLike):
        self.path = lock_path(folder)
        self.folder = Path(folder)

    def __enter__(self) -> "dataset_lock":
        self.path.parent.mkdir(parents=True, exist_ok=True)
        me = {"host": socket.gethostname(), "pid": os.getpid(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except OSError as err:
                if err.errno != errno.EEXIST:
                    raise
                holder = read_lock(self.folder) or {}
                if _alive(holder):
                    raise DatasetLocked(
                        f"dataset {self.folder} is being written by pid {holder.get('pid')} on "
                        f"{holder.get('host')} (since {holder.get('started')}); lock file {self.path}") from None
                log.warning("taking over the stale lock of dead pid %s on %s: %s", holder.get("pid"),
                            holder.get("host"), self.path)
                self.path.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            return self
        raise DatasetLocked(f"could not take the lock {self.path}")

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)
