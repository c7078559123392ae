"""The project's one atomic writer: a file is written under a temporary name in its folder and
renamed into place, so a reader never sees half a file and an error leaves nothing behind.

Temporary names are ``.<name>.<pid>.partial`` (:func:`temp_path`): the batch renderer tells its
own temporaries from those of a killed run by this name. A new file gets the mode of any new
file (``0666`` less the umask), not the ``0600`` of ``tempfile.mkstemp``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

PARTIAL = ".partial"


def temp_path(path: str | os.PathLike) -> Path:
    """``.<name>.<pid>.partial`` beside ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}.{os.getpid()}{PARTIAL}")


def atomic_write(
    path: str | os.PathLike, write: Callable, mode: str = "wb", sync: bool = False
) -> Path:
    """Call ``write(file)`` on a temporary file beside ``path`` (parents created), then rename it
    onto ``path``. ``mode``: ``"wb"`` or ``"w"`` (UTF-8 text); ``sync``: fsync before the
    rename, for files that must survive a power cut once renamed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8"})) as f:
            write(f)
            if sync:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
