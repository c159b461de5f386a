"""``activepick bench TARGET --json OUT``: measure one layer, write its figures as JSON.

Every benchmark module has ``configure(parser)`` for its own options and
``run(args) -> dict`` that returns its figures; this wrapper adds the machine, the
command, the wall time and the peak memory (resident set) of the process.
"""

from __future__ import annotations

import argparse
import importlib
import json
import platform
import resource
import sys
import time
from pathlib import Path

from tools import __version__
from tools.argtypes import rng_seed

# target -> module. Add a line here for a new benchmark.
BENCHES: dict[str, str] = {
    "robot": "tools.bench_robot",
    "estimation": "tools.bench_estimation",
    "sim": "tools.bench_sim",
    "perception": "tools.bench_perception",
    "planning": "tools.bench_planning",
    "active": "tools.bench_active",
}


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    for name, module in BENCHES.items():
        p = sub.add_parser(name, help=f"benchmark {name}")
        p.add_argument("--json", type=Path, required=True, help="where to write the figures")
        p.add_argument("--seed", type=rng_seed, default=0, help="seed of every random choice")
        p.set_defaults(_bench=module)
        importlib.import_module(module).configure(p)


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    figures = importlib.import_module(args._bench).run(args)
    report = {
        "target": args.target,
        "command": "activepick " + " ".join(sys.argv[1:]),
        "version": __version__,
        "machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine()},
        "wall_s": time.perf_counter() - t0,
        "peak_rss_mb": peak_rss_mb(),
        **figures,
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(report, indent=2) + "\n")
    print(json.dumps(report, indent=2))
    return 0
