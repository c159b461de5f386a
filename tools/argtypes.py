"""Argument types for the command line: counts, seeds and fractions checked where parsed, named in the error."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def at_least(minimum: int, maximum: int | None = None) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``minimum`` (and <= ``maximum``; argparse names the option)."""
    rule = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer {rule}, got {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"must be an integer {rule}, got {value}")
        return value

    parse.__name__ = f"integer {rule}"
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


# numpy's generators take no negative seeds; OMPL's is 32 bits (and some take seed + k)
rng_seed = at_least(0, 2**31 - 1)
fraction = number_in(0.0, 1.0)
non_negative_number = number_in(0.0, float("inf"))
positive_number = number_in(0.0, float("inf"), low_open=True)


def ompl_planner(text: str) -> str:
    """An argparse ``type``: the name of an OMPL geometric planner the installed bindings provide."""
    from planning.motion import planner_names

    names = planner_names()
    if text not in names:
        raise argparse.ArgumentTypeError(f"unknown OMPL planner {text!r}; valid planners: {', '.join(names)}")
    return text


class OrderedPair(argparse.Action):
    """An argparse ``action`` for ``nargs=2``: two numbers, the first not above the second."""

    def __call__(self, parser, namespace, values, option_string=None):
        if values[0] > values[1]:
            lo, hi = self.metavar if isinstance(self.metavar, tuple) else ("LO", "HI")
            parser.error(f"argument {option_string}: {lo} must not be above {hi}, got {values[0]:g} {values[1]:g}")
        setattr(namespace, self.dest, values)


def add_radius_range(parser: argparse.ArgumentParser) -> None:
    """``--radius-range LO HI``: the simulated pipes' radii in metres (None: the scene generator's)."""
    parser.add_argument(
        "--radius-range",
        type=positive_number,
        nargs=2,
        default=None,
        action=OrderedPair,
        metavar=("LO", "HI"),
        help="pipe radii of the generated scenes, m (default: the generator's 0.012-0.02; the Cyton's gripper "
        "takes up to 0.013)",
    )


def radius_range_setting(args: argparse.Namespace) -> dict:
    """The ``SceneConfig`` setting ``--radius-range`` makes: none when it was not given."""
    return {} if args.radius_range is None else {"radius_range_m": tuple(args.radius_range)}
