"""Atomic file writing: write to a temporary name in the same folder, then rename.

A reader (or a crash) never sees a half-written file: the rename is atomic on POSIX.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: the mode of every file written: the usual rw-r--r-- (under the umask of the start)
FILE_MODE = 0o666 & ~_umask()


def atomic_write(path, write_fn, suffix: str = "") -> None:
    """Call ``write_fn(tmp_path)`` to write a temporary file, then rename it to ``path``.
    The file gets :data:`FILE_MODE`, not the temporary file's private 0600, so that other
    users (a viewer, a render farm) can read every file of a run."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix,
                               dir=path.parent)
    os.close(fd)
    try:
        write_fn(tmp)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str) -> None:
    """``text`` as UTF-8, atomically."""
    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)

    atomic_write(path, write)


def atomic_write_json(path, data) -> None:
    """``data`` as JSON indented by 2, with a final newline, atomically."""
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
