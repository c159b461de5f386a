"""Writing files that other processes may read, or write, at the same time (the caches)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["write_text_atomic"]


def write_text_atomic(path: Path | str, text: str) -> None:
    """Write ``text`` to ``path`` whole or not at all, however many processes write it at once.

    The text goes to a temporary file of this call's own beside ``path``, then replaces it: a
    reader sees the old file or the new one, never a part. A shared temporary name failed when
    two demos built the same template cache together (the second rename found the file gone).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
