"""Atomic file writes: a temp file in the target folder, fsync, then ``os.replace``.

A crash or kill leaves either the old file or the new one, never a partial file under
the final name. Temp names start with a dot, so dataset readers skip them.
"""

from __future__ import annotations

import os
import shutil
import uuid
from contextlib import contextmanager
from pathlib import Path


def _tmp_path(final: Path) -> Path:
    # leading dot: ignored by pyarrow/pandas dataset discovery and by completed_run_ids
    return final.with_name(f".{final.name}.{os.getpid()}.{uuid.uuid4().hex}.tmp")


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    if os.name != "posix":  # pragma: no cover - directories cannot be opened on Windows
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some filesystems refuse directory fsync
        pass
    finally:
        os.close(fd)


class AtomicFile:
    """``with AtomicFile(final) as tmp:`` write ``tmp``; on success it is fsync'ed and moved
    onto ``final``, on any error (or kill before the rename) ``final`` is untouched."""

    def __init__(self, final: Path):
        self.final = Path(final)
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        self.final.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = _tmp_path(self.final)
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is None:
            try:
                _fsync_file(self.tmp)
                os.replace(self.tmp, self.final)
            except BaseException:
                self.tmp.unlink(missing_ok=True)
                raise
            _fsync_dir(self.final.parent)
        else:
            self.tmp.unlink(missing_ok=True)
        return False


def atomic_write(final: Path, write_fn) -> None:
    """Call ``write_fn(tmp_path)``, fsync, then ``os.replace(tmp, final)``; clean up on error."""
    with AtomicFile(final) as tmp:
        write_fn(tmp)


@contextmanager
def atomic_dir(final: Path):
    """``with atomic_dir(final) as tmp:`` fill the temporary sibling folder ``tmp``; on success it
    replaces ``final`` by renames, on error it is removed and ``final`` stays as it was."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        swap_folder(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def swap_folder(new: Path, final: Path) -> None:
    """Put the complete folder ``new`` in place of ``final`` by renames: the old ``final`` is
    moved aside first and moved back if the second rename fails, then deleted. At every
    moment ``final`` is either the old folder or the new one (or, between the two renames,
    absent while the old one waits beside it under a hidden name)."""
    old = None
    if final.exists():
        old = final.parent / f".{final.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(final, old)
    try:
        os.replace(new, final)
    except BaseException:
        if old is not None:
            os.replace(old, final)
        raise
    _fsync_dir(final.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
