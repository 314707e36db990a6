"""Flags that agree across commands (issue 17): --out everywhere, twin-only flags refused alone."""

import pytest

from gaitbot.cli import build_parser, main


@pytest.mark.parametrize("argv", [
    ["compare", "t.csv", "--robot", "r.toml", "--out", "x.png"],
    ["compare", "t.csv", "--robot", "r.toml", "--plot", "x.png"],       # the old spelling, hidden
    ["export-mjcf", "thesis-1", "--out", "x.png"],
    ["export-mjcf", "thesis-1", "-o", "x.png"],
    ["export-mjcf", "thesis-1", "--output", "x.png"],
])
def test_out_and_the_old_spellings_land_in_one_place(argv):
    assert build_parser().parse_args(argv).out == "x.png"


@pytest.mark.parametrize("command, hidden", [("compare", "--plot PNG"), ("compare", "--plot "),
                                             ("export-mjcf", "--output")])
def test_old_spellings_are_not_advertised(capsys, command, hidden):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert "--out" in text and hidden not in text


@pytest.mark.parametrize("flag", [["--faster"], ["--held"], ["--trace", "t.csv"], ["--calibration", "c.toml"]])
def test_emulate_twin_flags_without_robot_are_refused(capsys, flag):
    assert main(["emulate", "--servo", "xl430-w250:1", *flag]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"error: {flag[0]}: only with --robot" in err
