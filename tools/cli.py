"""``activepick``: one entry point, one module per subcommand.

Each subcommand module has ``configure(parser)`` and ``run(args) -> int``; it is imported only
when its command runs, so ``activepick --help`` stays fast and a broken optional part cannot
break the others.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from tools import __version__

# name -> (module, one-line help). Add a line here for a new subcommand.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("tools.demo", "the main job end to end, on built-in defaults"),
    "robot": ("tools.robot_cmd", "summarise a robot model and check its FK/IK"),
    "bench": ("tools.bench", "measure a layer and write the figures as JSON"),
    "parse": ("tools.parse", "parse a cloud or recording into planes, cylinders, graphs and detections"),
    "scan": ("tools.scan", "drive the (simulated) arm through views of the box and record depth frames"),
    "calibrate": ("tools.calibrate", "hand-eye calibration from a recording (board, tracker or scans)"),
    "align": ("tools.align", "align a recording's views in one graph and fuse their clouds"),
    "plan": ("tools.plan", "plan (and execute) a pick of a target: grasp, collision-free path, timed trajectory"),
    "pick": ("tools.pick", "the active pick on a real rig: a Dynamixel Cyton and a RealSense camera"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="activepick",
        description="Active perception for bin picking: calibrate, scan, align, parse, detect, look again, pick.",
    )
    parser.add_argument("--version", action="version", version=f"activepick {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(_module=module)
        importlib.import_module(module).configure(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    run = importlib.import_module(args._module).run
    try:
        return int(run(args) or 0)
    except KeyboardInterrupt:
        print("activepick: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of the output went away (`| head`): stop quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error when Python flushes
        return 141
    except Exception as e:  # the layers' own errors say what was wrong: print them, not a traceback
        from pydantic import ValidationError

        from tools.errors import user_facing, validation_summary

        if isinstance(e, ValidationError):  # settings the options made: each field, its rule and the value
            print(f"activepick {args.command}: bad {e.title} settings: {validation_summary(e)}", file=sys.stderr)
            return 1
        if not user_facing(e):
            raise
        print(f"activepick {args.command}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
