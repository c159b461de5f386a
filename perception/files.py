"""The caches' files: written whole however many processes write them, keyed by the code that made them."""

from __future__ import annotations

import glob
import hashlib
import os
import tempfile
from functools import cache
from pathlib import Path

__all__ = ["remove_other_versions", "source_digest", "write_text_atomic"]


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


def remove_other_versions(path: Path | str) -> list[Path]:
    """Delete the files beside ``path`` named like it up to its last ``-``: a cache file named
    ``<key>-<code digest><suffix>``, the same result made by other code, which a cache keyed by
    the code never reads again (each change of the code had left one more file: 451 templates in
    one developer's cache). Returns the files removed.

    A process running other code may be reading one of them just then: cache readers take a
    vanished file for a miss (``FileNotFoundError``: make it again).
    """
    path = Path(path)
    prefix = path.name[: path.name.rindex("-") + 1]
    removed = []
    for f in path.parent.glob(glob.escape(prefix) + "*" + path.suffix):
        if f.name != path.name and "-" not in f.name[len(prefix) :]:
            f.unlink(missing_ok=True)
            removed.append(f)
    return removed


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
