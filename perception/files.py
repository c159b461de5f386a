"""The caches' files: written whole however many processes write them, keyed by the code that made them."""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import cache
from pathlib import Path

__all__ = ["source_digest", "write_text_atomic"]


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


@cache
def source_digest(package_dir: Path) -> str:
    """A hash of every ``.py`` file under ``package_dir``, by path and content.

    Part of a cache key: what other code made is another result (a version to bump by hand was
    forgotten: a draft's templates, 4 mm shorter in the branch, were read back by the benchmarks
    of the code after it).
    """
    h = hashlib.sha256()
    for f in sorted(Path(package_dir).rglob("*.py")):
        h.update(f.relative_to(package_dir).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()
