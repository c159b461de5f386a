"""Argument types for the command line: counts, seeds and fractions checked where parsed, named in the error."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def at_least(minimum: int) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``minimum`` (argparse names the option in its error)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


positive = at_least(1)
non_negative = at_least(0)


def number_in(low: float, high: float, low_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type``: a finite number in [low, high] (or (low, high] with ``low_open``)."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{']' if math.isfinite(high) else ')'}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number in {interval}, got {text!r}") from None
        inside = low < value <= high if low_open else low <= value <= high
        if not (inside and math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"must be a number in {interval}, got {value:g}")
        return value

    parse.__name__ = f"number in {interval}"
    return parse


rng_seed = non_negative  # numpy's generators take no negative seeds
fraction = number_in(0.0, 1.0)
non_negative_number = number_in(0.0, float("inf"))
positive_number = number_in(0.0, float("inf"), low_open=True)
