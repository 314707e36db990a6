"""``evolve --record`` (the best so far, replayed as it improves) and ``adapt --record`` (every trial)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rrd_read import columns, series, verify

from gaitbot.cli import main
from gaitbot.evolve import repertoire as rep


def test_evolve_replays_each_new_best_one_after_another_and_the_report_links_it(tmp_path, capsys):
    rrd = tmp_path / "run" / "evolve.rrd"  # inside the run folder, made by evolve
    assert main(["evolve", "--model", "thesis-1", "--generations", "3", "--duration", "2", "--no-render",
                 "--threads", "1", "--out", str(tmp_path / "run"), "--record", str(rrd)]) == 0
    verify(rrd)
    cols = columns(rrd)
    history = [ln.split(",") for ln in (tmp_path / "run/history.csv").read_text().splitlines()]
    best = np.array([float(r[history[0].index("best_so_far")]) for r in history[1:]])
    improved = int(np.sum(np.diff(np.concatenate([[-np.inf], best])) > 0))
    texts = [x[0] for x in cols["/events/log"]["TextLog:text"]]
    assert len(texts) == improved >= 1 and texts[0].startswith("generation 1: best so far")
    score = cols["/score/best_so_far"]
    assert score["generation"] == list(range(1, len(best) + 1)) and "time" not in score
    assert np.array_equal([x[0] for x in score["Scalars:scalars"]], best)
    t, _ = series(rrd, "/joints/fl/fl_hip/present")
    assert t[-1] >= (improved * 2.0 - 0.1) * 1e9  # the replays follow one another on the timeline
    torso = np.array([x[0] for x in cols["/twin/bodies/torso"]["Transform3D:translation"]])
    last = torso[-int(2 * 30) - 1:]  # the last replay: the final best, which walked best_so_far[-1]
    assert float(np.hypot(*(last[-1, :2] - last[0, :2]))) == pytest.approx(best[-1], rel=0.05)
    assert main(["report", str(tmp_path / "run"), "--no-video"]) == 0
    html = (tmp_path / "run/report.html").read_text()
    assert '<a href="evolve.rrd">evolve.rrd</a>' in html and f"rerun {rrd}" in html


def test_adapt_replays_every_trial(tmp_path):
    d = rep.create(tmp_path / "rep", "thesis-2", seed=3, config=rep.RepertoireConfig(evaluations=50, emitters=2,
                                                                                      batch_size=25),
                   duration_s=0.5, nthread=1)
    rep.run(d, nthread=1)
    rrd = tmp_path / "ad.rrd"
    assert main(["adapt", "--repertoire", str(d), "--disable", "fl_hip", "--max-trials", "2", "--threads", "1",
                 "--out", str(tmp_path / "a.json"), "--record", str(rrd)]) == 0
    verify(rrd)
    trials = json.loads((tmp_path / "a.json").read_text())["trials"]
    texts = [x[0] for x in columns(rrd)["/events/log"]["TextLog:text"]]
    assert len(texts) == len(trials) and texts[0].startswith(f"trial 1: cell {trials[0]['cell']}")
    t, v = series(rrd, "/joints/fl/fl_hip/present")
    assert len(t) >= len(trials) * 15 and 100 <= v.min() <= v.max() <= 260  # every trial, in degrees
