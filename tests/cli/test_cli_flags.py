"""Flags that agree across commands (issue 17): --out everywhere, twin-only flags refused alone."""

from pathlib import Path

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


@pytest.mark.parametrize("argv, words", [
    (["experiment", "thesis", "--out", "{tmp}/e", "--at", "3"], "--at: only with --summarize"),
    (["render", str(Path(__file__).resolve().parents[2] / "tests/hil/data/thesis-1.gait.json"), "--out", "{tmp}/g.gif", "--frames", "4"],
     "--frames: only for a .png strip"),
])
def test_a_flag_that_would_be_ignored_is_refused(tmp_path, capsys, argv, words):
    assert main([a.replace("{tmp}", str(tmp_path)) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert list(tmp_path.iterdir()) == []
