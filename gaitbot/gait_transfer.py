"""A gait's recorded transfer figure, as plain data: what deploy and upload read before they move.

``gaitbot transfer`` (and every ``gaitbot evolve --robot`` run) writes ``transfer.json`` beside
the gait file (docs/transfer.md). This module only reads it (no MuJoCo), so the hardware side
can say how far the twin's promise carries before anything moves.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

TRANSFER_JSON, TRANSFER_PNG = "transfer.json", "transfer.png"
P10_WARN = 0.5  # below this 10th-percentile distance kept, deploy warns: a gait that rarely transfers


def read_transfer_summary(gait_path: str | os.PathLike) -> dict[str, Any] | None:
    """The summary of the transfer.json beside ``gait_path`` if it is this gait's, else None."""
    path = Path(gait_path).parent / TRANSFER_JSON
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("summary"), dict):
        return None
    gait = data.get("gait")
    if gait is not None and Path(gait).name != Path(gait_path).name:
        return None  # another gait's figure in the same folder
    return {**data["summary"], "suite": data.get("suite"), "nominal_m": data.get("nominal_m")}


def summary_text(summary: dict[str, Any], samples: int | None = None) -> str:
    """A transfer summary (``TransferResult.summary()``, or transfer.json's) as one line."""
    of = f" of {samples}" if samples is not None else ""
    return (f"median kept {summary['median_kept']:.2f}, 10th percentile kept {summary['p10_kept']:.2f}, "
            f"{summary['share_keeping_80']:.0%}{of} samples keep ≥ 80 %, {summary['share_upright']:.0%} end upright")


def transfer_lines(gait_path: str | os.PathLike) -> tuple[str, str | None]:
    """(the plan's line about transfer, a one-line warning or None)."""
    s = read_transfer_summary(gait_path)
    if s is None:
        return ("transfer: not measured",
                f"no transfer figure for {gait_path}: how far its twin distance carries to a real bench is "
                f"unknown; run `gaitbot transfer {gait_path}` first")
    line = f"transfer ({s.get('suite')}): {summary_text(s)}"
    if s["p10_kept"] < P10_WARN:
        return line, (f"this gait keeps under {P10_WARN:.0%} of its distance in 1 of 10 nearby worlds "
                      f"(10th percentile kept {s['p10_kept']:.2f}): it may not walk on the bench; "
                      "evolve it with --robot (docs/transfer.md)")
    return line, None
