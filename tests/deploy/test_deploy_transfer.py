"""deploy and upload say how far the gait's twin distance carries (issue 14, part 4)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GAIT = ROOT / "docs" / "results" / "thesis" / "thesis-2" / "seed4" / "best.json"
ROBOT = ROOT / "calibration" / "thesis-2-xl430.robot.toml"


def _summary(p10: float) -> dict:
    return {"format": "gaitbot.transfer/1", "suite": "transfer-v1", "gait": "best.json", "nominal_m": 4.3,
            "summary": {"median_kept": 0.9, "p10_kept": p10, "share_keeping_80": 0.7, "share_upright": 1.0},
            "factors": [], "samples": []}


@pytest.mark.parametrize("command", ["deploy", "upload"])
@pytest.mark.parametrize("p10,warned", [(None, "run `gaitbot transfer"), (0.3, "10th percentile kept 0.30"),
                                        (0.8, None)])
def test_the_plan_names_the_transfer_figure_and_warns(tmp_path, command, p10, warned):
    gait = tmp_path / "best.json"
    shutil.copy(GAIT, gait)
    if p10 is not None:
        (tmp_path / "transfer.json").write_text(json.dumps(_summary(p10)))
    proc = subprocess.run([sys.executable, "-m", "gaitbot", command, str(gait), "--robot", str(ROBOT), "--dry-run"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    if p10 is None:
        assert "transfer: not measured" in proc.stdout
    else:
        assert f"10th percentile kept {p10:.2f}" in proc.stdout
    warnings = [line for line in proc.stdout.splitlines() if line.startswith("warning:") and "transfer" in line]
    assert "transfer" not in proc.stderr  # stderr is for errors: one line, as every command
    assert (len(warnings) == 1 and warned in warnings[0]) if warned else not warnings
