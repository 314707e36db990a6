"""Replays say what they can promise; rerecord rewrites what was recorded (issue 13)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from gaitbot.evolve.replay import replay
from gaitbot.evolve.rerecord import rerecord
from gaitbot.evolve.versions import running_versions, version_note
from gaitbot.gait import Gait

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results" / "thesis"


def _gaitbot(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gaitbot", *args], capture_output=True, text=True)


def _edit(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


@pytest.fixture
def run_copy(tmp_path) -> Path:
    """A committed run folder (best.json + config.json), copied."""
    dst = tmp_path / "seed4"
    shutil.copytree(RESULTS / "thesis-2" / "seed4", dst)
    return dst


def test_same_versions_replay_exactly_without_a_note(run_copy):
    proc = _gaitbot("simulate", str(run_copy / "best.json"))
    assert proc.returncode == 0, proc.stderr
    assert "note:" not in proc.stdout and "recorded:" not in proc.stdout
    assert repr(Gait.load(run_copy / "best.json").fitness) in proc.stdout


@pytest.mark.parametrize("where", ["config", "provenance"])
def test_another_mujoco_gives_one_line_naming_both_versions(run_copy, where):
    def older(d):
        (d if where == "config" else d["provenance"])["versions"]["mujoco"] = "3.3.7"
    _edit(run_copy / ("config.json" if where == "config" else "best.json"), older)
    if where == "provenance":  # only the gait file speaks: no config beside it
        (run_copy / "config.json").unlink()
    proc = _gaitbot("simulate", str(run_copy / "best.json"))
    assert proc.returncode == 0 and "Traceback" not in proc.stderr
    notes = [line for line in proc.stdout.splitlines() if line.startswith("note:")]
    assert notes == [f"note: recorded under mujoco 3.3.7, this is mujoco {mujoco.__version__}: "
                     "the distance will differ (physics is chaotic in small changes)"]
    assert proc.stdout.index("note:") < proc.stdout.index("fitness:")
    assert not replay(run_copy / "best.json").exact


def test_a_changed_twin_is_named_even_under_the_same_versions(run_copy):
    def other_twin(d):
        d["evaluation"]["twin_fingerprint"]["probe_sha256"] = "0" * 64
    _edit(run_copy / "config.json", other_twin)
    r = replay(run_copy / "best.json")
    assert r.version_note is not None and "fingerprint differs" in r.version_note
    assert not r.exact
    assert r.row["fitness"] == r.recorded_fitness  # still the same physics here: the number stands


def test_version_note_rules():
    now = running_versions()
    assert version_note(None, now) is None
    assert version_note(now, now, twin_changed=False) is None
    assert "numpy 1.0" in version_note({**now, "numpy": "1.0"}, now)
    assert "may differ" in version_note({**now, "gaitbot": "0.0.1"}, now)
    assert version_note({**now, "gaitbot": "0.0.1"}, now, twin_changed=False) is None


def test_render_and_report_say_it_too(run_copy):
    _edit(run_copy / "config.json", lambda d: d["versions"].update(mujoco="3.3.7"))
    proc = _gaitbot("report", str(run_copy), "--no-video", "--out", str(run_copy / "r.html"))
    assert proc.returncode == 0, proc.stderr
    assert "note: recorded under mujoco 3.3.7" in proc.stderr
    assert "recorded under mujoco 3.3.7" in (run_copy / "r.html").read_text()


def test_rerecord_rewrites_only_the_recorded_numbers_and_versions(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(RESULTS, results)
    best = results / "thesis-2" / "seed4" / "best.json"
    true = Gait.load(best)
    # as if recorded under another MuJoCo: another number, another version
    _edit(best, lambda d: (d.update(fitness=1.25), d["provenance"].update(distance_m=1.25, versions={
        **d["provenance"]["versions"], "mujoco": "3.3.7"})))
    _edit(results / "thesis-2" / "seed4" / "config.json", lambda d: d["versions"].update(mujoco="3.3.7"))
    _edit(results / "summary.json", lambda d: d["models"]["thesis-2"]["best_at_compared"].__setitem__(4, 1.25))

    check = _gaitbot("rerecord", str(results), "--check")
    assert check.returncode == 1 and "1 of 15 recorded numbers would change" in check.stdout
    assert Gait.load(best).fitness == 1.25  # --check wrote nothing

    done = rerecord([results])
    assert [d.path for d in done if d.changed] == [best]
    again = Gait.load(best)
    assert again.fitness == true.fitness and again.genome == true.genome
    assert again.provenance["distance_m"] == true.provenance["distance_m"]
    assert again.provenance["versions"]["mujoco"] == mujoco.__version__
    cfg = json.loads((results / "thesis-2" / "seed4" / "config.json").read_text())
    assert cfg["versions"]["mujoco"] == mujoco.__version__ and cfg["format"] == "gaitbot.run/1"
    summary = json.loads((results / "summary.json").read_text())
    assert summary["models"]["thesis-2"]["best_at_compared"][4] == true.fitness
    assert summary["rerecorded"]["versions"]["mujoco"] == mujoco.__version__
    r = replay(best)
    assert r.exact and r.version_note is None
    assert _gaitbot("rerecord", str(results), "--check").returncode == 0


def test_rerecord_refuses_a_path_without_runs(tmp_path):
    proc = _gaitbot("rerecord", str(tmp_path))
    assert proc.returncode == 2 and "no run's best.json" in proc.stderr and "Traceback" not in proc.stderr
