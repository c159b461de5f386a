"""Which exceptions are the user's input being wrong (printed plainly) rather than bugs."""

from __future__ import annotations

import importlib

# Root errors of the layers; a layer that does not exist yet is simply skipped.
_ROOTS = (
    ("robot.errors", "RobotError"),
    ("perception.errors", "PerceptionError"),
    ("estimation.errors", "EstimationError"),
    ("planning.errors", "PlanningError"),
    ("tools.errors", "ToolError"),
)


class ToolError(Exception):
    """A command-line argument or file that the tools cannot use."""


def user_facing(e: BaseException) -> bool:
    if isinstance(e, FileNotFoundError | IsADirectoryError | NotADirectoryError):
        return True
    for module, name in _ROOTS:
        try:
            root = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            continue
        if isinstance(e, root):
            return True
    return False


def validation_summary(e) -> str:
    """A pydantic ValidationError on one line: each field, what it must be, the value it got."""
    out = []
    for x in e.errors():
        where = ".".join(map(str, x["loc"]))
        if x["type"] == "value_error":  # the project's validators name the value themselves
            what = x["msg"].removeprefix("Value error, ")
        else:
            what = f"{x['msg']}, got {x['input']!r}"
        out.append(f"{where}: {what}" if where else what)
    return "; ".join(out)


# a recording's own files and folders (perception.recording): an output must not replace them
_RECORDING_PARTS = ("meta.json", "frames.jsonl", "truth.json", "depth", "board", "truth")


def check_output(option: str, path, inputs=()) -> None:
    """Make ``path``'s folder and refuse a path that cannot be a file, before any work is done.

    ``inputs``: files and recording folders the command reads; an output may not replace one of
    them, nor a recording's own files (its ``calibration.json`` may be written: that is its place).

    Raises:
        ToolError: naming ``option`` (e.g. ``--json``) when the folder cannot be made, the path is a
            folder, or it would overwrite an input.
    """
    from pathlib import Path

    path = Path(path)
    target = path.resolve()
    for given in map(Path, inputs):
        parts = [given / p for p in _RECORDING_PARTS] if given.is_dir() else [given]
        for part in parts:
            if target == part.resolve() or part.resolve() in target.parents:
                raise ToolError(f"{option} {path} would overwrite the input {part}: choose another path")
    make_folder(option, path.parent, of=path)
    if path.is_dir():
        raise ToolError(f"{option} {path}: is a folder, not a file name")


def make_folder(option: str, folder, of=None) -> None:
    """Make ``folder`` (and its parents) for the output ``option`` names, before any work is done.

    Raises:
        ToolError: naming ``option`` and the path given (``of``, when the folder is its parent).
    """
    from pathlib import Path

    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        what = f"{of}: cannot make its folder" if of is not None else f"{folder}: cannot make the folder"
        raise ToolError(f"{option} {what} ({e.strerror})") from None


def check_recording(path) -> None:
    """Refuse a path that is not a recording folder, saying what it is instead."""
    from pathlib import Path

    path = Path(path)
    if path.is_file():
        raise ToolError(f"{path}: a file, not a recording folder (activepick scan --out makes one)")
    if not path.is_dir():
        raise FileNotFoundError(f"recording folder not found: {path}")
