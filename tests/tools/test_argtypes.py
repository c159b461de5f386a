"""The command line: numbers checked where they are parsed, with the option named; defaults the library's."""

import pytest
from pydantic import ValidationError

from perception.sim.scene import SceneConfig
from tools.cli import main
from tools.errors import validation_summary


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["robot", "--trials", "-1"], "--trials: must be an integer >= 1, got -1"),
        (["bench", "sim", "--json", "x.json", "--scenes", "0"], "--scenes: must be an integer >= 1, got 0"),
        (["scan", "--sim", "--views", "two", "--out", "rec"], "--views: must be an integer >= 1, got 'two'"),
        (["demo", "--seed", "-1"], "--seed: must be an integer in [0, 2147483647], got -1"),
        (["plan", "--scene", "s.json", "--target", "0", "--json", "p.json", "--seed", str(2**64 - 1)], "--seed: must"),
        (["plan", "--scene", "s.json", "--target", "0", "--json", "p.json", "--plane-margin", "-5"], "--plane-margin"),
        (["bench", "active", "--json", "x.json", "--goal", "1.5"], "--goal: must be a number in (0, 1], got 1.5"),
        (["bench", "active", "--json", "x.json", "--min-part-visible", "x"], "must be a number in [0, 1], got 'x'"),
        (
            ["bench", "perception", "--json", "x.json", "--levels", "0.1", "-0.1"],
            "--levels: must be a number in [0, inf)",
        ),
        (["calibrate", "rec", "--json", "x.json", "--corner-sigma-px", "nan"], "--corner-sigma-px: must be a number"),
        (["calibrate", "rec", "--json", "x.json", "--encoder-sigma-deg", "inf"], "--encoder-sigma-deg: must be a"),
        (["align", "rec", "--json", "x.json", "--voxel-mm", "-1"], "--voxel-mm: must be a number in [0, inf)"),
        (["demo", "--calibration", "c.json", "--recalibrate"], "not allowed with argument --calibration"),
        (
            ["plan", "--scene", "s.json", "--target", "0", "--json", "p.json", "--planner", "RRTconnect"],
            "--planner: unknown OMPL planner 'RRTconnect'; valid planners: ",
        ),
        (["bench", "planning", "--json", "x.json", "--planner", "Foo"], "unknown OMPL planner 'Foo'"),
        (
            ["scan", "--sim", "--out", "rec", "--radius-range", "0.02", "0.01"],
            "--radius-range: LO must not be above HI",
        ),
        (
            ["bench", "planning", "--json", "x.json", "--radius-range", "0", "0.01"],
            "--radius-range: must be a number in (0",
        ),
        (["scan", "--sim", "--out", "rec", "--distance", "0.5", "0.3"], "--distance: MIN must not be above MAX"),
        (["bench", "planning", "--json", "x.json", "--radius-range", "0.05", "0.01"], "LO must not be above HI"),
    ],
)
def test_a_bad_number_is_refused_before_any_work(argv, named, capsys):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and named in capsys.readouterr().err


def test_calibrate_uses_the_librarys_corner_noise_unless_told():
    from estimation.config import NoiseConfig
    from tools.calibrate import build_config
    from tools.cli import build_parser

    parse = build_parser().parse_args
    default = build_config(parse(["calibrate", "rec", "--json", "out.json"]))
    assert default.graph.noise.corner_sigma_px == NoiseConfig().corner_sigma_px  # one default, the library's
    told = build_config(parse(["calibrate", "rec", "--json", "out.json", "--corner-sigma-px", "0.3"]))
    assert told.graph.noise.corner_sigma_px == 0.3


def test_settings_the_options_make_that_their_model_refuses_are_one_line_naming_the_field(capsys):
    # the option takes any text; the scan's model refuses it, naming the field and what is valid, before any work
    assert main(["scan", "--sim", "--out", "rec", "--camera", "nosuch"]) == 1
    err = capsys.readouterr().err.strip()
    assert (
        err == "activepick scan: bad scan settings: camera: Input should be 'xtion', 'kinect' or 'd405', got 'nosuch'"
    )
    # a field's own rule: named with the value it got
    with pytest.raises(ValidationError) as e:
        SceneConfig(n_objects=-2)
    assert validation_summary(e.value) == "n_objects: Input should be greater than or equal to 0, got -2"
