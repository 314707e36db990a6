"""``gaitbot report RUN``: one self-contained page, its figures and video really inside."""

import base64
import re

import pytest

from gaitbot.cli import main
from gaitbot.evolve.twin_backend import evolve
from gaitbot.gait import Gait
from gaitbot.report import ReportError, build_report, write_report
from gaitbot.twin import render

GL = render.gl_problem()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("report") / "run"
    evolve("thesis-3", out=d, seed=1, generations=2, duration_s=1.0, nthread=1, plot_every=0)
    return d


def data_uris(page):
    return [(kind, base64.b64decode(b64)) for kind, b64 in
            re.findall(r'src="data:([a-z]+/[a-z0-9]+);base64,([A-Za-z0-9+/=]+)"', page)]


def test_report_is_self_contained_with_every_section(run_dir):
    path = write_report(run_dir, video_s=0.5)
    page = path.read_text(encoding="utf-8")
    assert path == run_dir / "report.html"
    for heading in ("Fitness per generation", "Best gait", "Fitness terms", "Angle table", "Configuration",
                    "Torso over the evaluation"):
        assert heading in page
    assert not re.search(r'(src|href)="(https?:|//|file:)', page)  # nothing outside the page
    uris = data_uris(page)
    pngs = [b for kind, b in uris if kind == "image/png"]
    assert len(pngs) >= 4 and all(b.startswith(b"\x89PNG\r\n\x1a\n") for b in pngs)
    videos = [(kind, b) for kind, b in uris if kind in ("video/mp4", "image/gif")]
    if GL is None:
        assert len(videos) == 1
        kind, blob = videos[0]
        assert (b"ftyp" in blob[:16]) if kind == "video/mp4" else blob.startswith(b"GIF8")
    else:
        assert "no video:" in page
    gait = Gait.load(run_dir / "best.json")
    cells = [float(x) for x in re.findall(r"<td class=n>([0-9.]+)</td>", page.split("Angle table")[1])]
    assert cells[:gait.n_joints] == gait.angles_deg[0].tolist()
    assert f"{gait.provenance['distance_m']:.6g}" in page  # the fitness terms, as best.json has them


def test_report_uses_the_runs_own_video_and_can_leave_it_out(run_dir, tmp_path):
    page = build_report(run_dir, video=False, trace_gait=False)
    assert "video left out" in page and "video/mp4" not in page
    (run_dir / "best.gif").write_bytes(b"GIF89a-fake-but-embedded")
    try:
        page = build_report(run_dir, trace_gait=False)
        assert base64.b64encode(b"GIF89a-fake-but-embedded").decode() in page
        assert "best.gif from the run folder" in page
    finally:
        (run_dir / "best.gif").unlink()


def test_report_errors(tmp_path, capsys):
    with pytest.raises(ReportError, match="no such run folder"):
        build_report(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReportError, match="config.json"):
        build_report(tmp_path / "empty")
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "gaitbot run folder" in capsys.readouterr().err


def test_cli_report(run_dir, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", str(run_dir), "--out", str(out), "--no-video"]) == 0
    assert out.read_text(encoding="utf-8").startswith("<!doctype html>")
    assert str(out) in capsys.readouterr().out


def test_a_damaged_run_is_replayed_on_its_damaged_body(run_dir, tmp_path):
    import json
    import shutil

    from gaitbot.twin.render import trace
    from gaitbot.twin.trials import Damage

    hurt = tmp_path / "hurt"
    shutil.copytree(run_dir, hurt)
    cfg = json.loads((hurt / "config.json").read_text())
    cfg["evaluation"]["damage"] = {"disabled": ["fl_knee"], "locked": {}}
    (hurt / "config.json").write_text(json.dumps(cfg))
    page = build_report(hurt, video=False)
    assert "Evolved on a damaged body: disabled fl_knee" in page
    gait = Gait.load(hurt / "best.json")
    limp = trace("thesis-3", gait, duration_s=1.0, damage=Damage(disabled=("fl_knee",)))
    intact = trace("thesis-3", gait, duration_s=1.0)
    assert f"{intact.distance_m[-1]:.3f}" != f"{limp.distance_m[-1]:.3f}"  # the check can fail
    assert f"planar distance {limp.distance_m[-1]:.3f} m" in page


def test_a_walk_run_plots_its_flipped_term(tmp_path):
    d = tmp_path / "walk"
    evolve("thesis-3", out=d, seed=1, generations=2, duration_s=0.5, nthread=1, plot_every=0, fitness="walk")
    page = build_report(d, video=False, trace_gait=False)
    shown = re.search(r'alt="terms per generation: ([^"]+)"', page).group(1).split(", ")
    assert shown[0] == "fitness" and {"flipped", "forward_m", "tilt_s"} <= set(shown)


def test_cli_report_says_each_slow_step_and_names_a_gait_files_folder(run_dir, tmp_path, capsys):
    assert main(["report", str(run_dir), "--out", str(tmp_path / "r.html"), "--video-s", "0.2"]) == 0
    err = capsys.readouterr().err
    assert "replaying the best gait's 1 s in the twin" in err
    assert ("rendering 0.2 s of the best gait" in err) == (GL is None)
    assert main(["report", str(run_dir / "best.json")]) == 2
    err = capsys.readouterr().err
    assert "a file, not a run folder" in err and f"gaitbot report {run_dir}" in err and "--out" not in err
    assert main(["report", str(run_dir), "--out", ""]) == 2
    assert "--out: empty" in capsys.readouterr().err
