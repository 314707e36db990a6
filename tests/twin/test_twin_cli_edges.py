"""Rough edges a newcomer hits in simulate, render, report and export-mjcf (issue 17)."""

import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from gaitbot.cli import main

ROOT = Path(__file__).resolve().parents[2]
GAIT = ROOT / "tests" / "hil" / "data" / "thesis-1.gait.json"
UNWRITABLE = "/proc/gaitbot-no-such-folder"   # not writable, not even for root


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


@pytest.mark.parametrize("argv, flag", [
    (["render", str(GAIT), "--out", f"{UNWRITABLE}/g.png"], "--out"),
    (["render", str(GAIT), "--out", f"{UNWRITABLE}/g.mp4"], "--out"),
    (["export-mjcf", "thesis-1", "--out", f"{UNWRITABLE}/m.xml"], "--out"),
    (["export-mjcf", "thesis-1", "-o", f"{UNWRITABLE}/m.xml"], "--out"),
])
def test_an_unwritable_output_is_refused_before_any_work(capsys, argv, flag):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err       # the error line only: no
    assert f"error: {flag} {UNWRITABLE}/" in err and "not writable" in err and "choose a" in err  # "rendering"


def test_an_output_under_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    assert main(["export-mjcf", "thesis-1", "--out", str(tmp_path / "f" / "m.xml")]) == 2
    assert "is a file, not a folder" in one_line_error(capsys)
    assert (tmp_path / "f").read_text() == "x"


def test_report_refuses_an_unwritable_page_before_replaying(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["evolve", "--model", "thesis-1", "--generations", "1", "--duration", "0.2", "--threads", "1",
                 "--plot-every", "0", "--no-render", "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["report", str(run), "--no-video", "--out", f"{UNWRITABLE}/r.html"]) == 2
    assert "--out" in one_line_error(capsys)
    # and the page wraps the genome, which is one long word
    assert main(["report", str(run), "--no-video"]) == 0
    page = (run / "report.html").read_text()
    assert "<span class=genome>" in page and ".genome{" in page and "overflow-wrap:anywhere" in page
    assert "(generation 1 of 1)" in page                # 1-based, like every number a person reads


def test_export_mjcf_takes_out_and_the_old_spellings(tmp_path, capsys):
    for flag in ("--out", "-o", "--output"):
        path = tmp_path / f"m{flag.strip('-')}.xml"
        assert main(["export-mjcf", "thesis-1", flag, str(path)]) == 0
        assert path.read_text().startswith("<mujoco")
    with pytest.raises(SystemExit):
        main(["export-mjcf", "--help"])
    helptext = capsys.readouterr().out
    assert "--out" in helptext and "--output" not in helptext and "-o " not in helptext


def _gait_with(tmp_path, edit) -> Path:
    data = json.loads(GAIT.read_text())
    edit(data)
    data.pop("genome", None)
    path = tmp_path / "g.json"
    path.write_text(json.dumps(data))
    return path


def test_an_off_grid_angle_prints_plain_numbers(tmp_path, capsys):
    path = _gait_with(tmp_path, lambda d: d["angles_deg"][0].__setitem__(0, 111))
    assert main(["simulate", str(path)]) == 2
    line = one_line_error(capsys)
    assert "111° is off the angle grid; use one of 110, 130, 150, 170, 190, 210, 230, 250°" in line
    assert "np.float64" not in line


@pytest.mark.parametrize("command", ["simulate", "render"])
def test_a_renamed_joint_names_the_file_and_the_joint(tmp_path, capsys, command):
    path = _gait_with(tmp_path, lambda d: d["joints"].__setitem__(0, "front_left_hip"))
    extra = ["--out", str(tmp_path / "x.png")] if command == "render" else []
    assert main([command, str(path), *extra]) == 2
    line = one_line_error(capsys)
    assert f"{path}: joint 'front_left_hip' is not a joint of model thesis-1" in line
    assert "fl_hip" in line and "gaits[0]" not in line
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("size", ["0x0", "0x480", "640x0", "640"])
def test_render_refuses_a_size_without_pixels(tmp_path, capsys, size):
    assert main(["render", str(GAIT), "--out", str(tmp_path / "g.png"), "--size", size]) == 2
    assert "--size" in one_line_error(capsys)
    assert not (tmp_path / "g.png").exists()


def test_a_video_gets_the_mode_every_other_file_gets(tmp_path):
    from gaitbot.files import write_text_atomic
    from gaitbot.twin.render import write_video

    frames = [np.full((8, 8, 3), k * 40, dtype=np.uint8) for k in range(3)]
    video = write_video(frames, tmp_path / "v.gif", fps=10)
    text = write_text_atomic(tmp_path / "t.txt", "x")
    from gaitbot.files import _UMASK

    mode = stat.S_IMODE(os.stat(video).st_mode)
    assert mode == stat.S_IMODE(os.stat(text).st_mode) == 0o666 & ~_UMASK   # not mkstemp's 0600


def test_generation_axes_show_whole_generations_from_one():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from gaitbot.evolve.plot import _generation_axis

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([1, 2, 3], [0.1, 0.2, 0.3])
    _generation_axis(ax)
    fig.canvas.draw()
    ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
    assert ticks and all(float(t).is_integer() for t in ticks) and min(ticks) >= 1
