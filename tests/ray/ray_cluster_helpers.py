"""A real Ray cluster on loopback for the ray backend's tests, and what they compare.

The cluster is started with ``scripts/ray-cluster.sh`` (the script users run), on
127.0.0.1 only, with a token of its own, and stopped by the process group the script
recorded, never by name.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "ray-cluster.sh"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cluster_env() -> dict[str, str]:
    """This process's environment with a fresh cluster token and Ray kept on loopback."""
    env = dict(os.environ)
    env["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    env["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    env.pop("RAY_ADDRESS", None)
    return env


def start_cluster(dir_: Path, port: int, num_cpus: int, env: dict[str, str], timeout_s: float = 300) -> str:
    out = subprocess.run(["bash", str(SCRIPT), "start", "--port", str(port), "--num-cpus", str(num_cpus),
                          "--dir", str(dir_)], env=env, capture_output=True, text=True, timeout=timeout_s)
    if out.returncode != 0:
        raise RuntimeError(f"ray-cluster.sh start failed: {out.stderr.strip()}")
    return f"127.0.0.1:{port}"


def stop_cluster(dir_: Path, env: dict[str, str], *, remove_ray_temp: bool = True) -> None:
    """Stop the cluster; remove Ray's temp folder too (its logs), unless told not to."""
    import shutil

    subprocess.run(["bash", str(SCRIPT), "stop", "--dir", str(dir_), "--grace", "10"], env=env,
                   capture_output=True, text=True, timeout=120)
    marker = Path(dir_) / "ray-temp-dir"
    if remove_ray_temp and marker.exists():
        ray_tmp = Path(marker.read_text().strip())
        if ray_tmp.name.startswith("gbray-") and ray_tmp.parent == Path("/tmp"):
            shutil.rmtree(ray_tmp, ignore_errors=True)


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def _ppid(pid: int) -> int:
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return -1


def _pgid(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[2]
    except (OSError, IndexError):
        return ""


def busy_workers(dir_: Path, task_name: str) -> list[int]:
    """Pids of this cluster's Ray worker processes now running ``task_name``.

    A worker is a child of the cluster's raylet (the raylet in the process group that
    ray-cluster.sh recorded); Ray titles a busy worker ``ray::<task name>``.
    """
    groups = set((Path(dir_) / "pgids").read_text().split())
    pids = [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit()]
    raylets = {p for p in pids if "raylet/raylet" in _cmdline(p) and _pgid(p) in groups}
    return [p for p in pids if _ppid(p) in raylets and _cmdline(p).startswith(f"ray::{task_name}")]


def deterministic_part(run_dir: Path) -> dict:
    """What the determinism contract covers: lineage.jsonl's bytes, history.csv without its
    wall times, checkpoint.json without elapsed_s and history_bytes, best.json without the run folder's name,
    config.json's GA settings and evaluation."""
    from gaitbot.evolve import deterministic_history

    run_dir = Path(run_dir)
    ck = json.loads((run_dir / "checkpoint.json").read_text())
    ck.pop("elapsed_s")
    ck.pop("history_bytes")  # history.csv's length: its wall-time columns grow a digit past 10 s
    best = json.loads((run_dir / "best.json").read_text())
    best["provenance"].pop("run")
    cfg = json.loads((run_dir / "config.json").read_text())
    return {"lineage": (run_dir / "lineage.jsonl").read_bytes(), "history": deterministic_history(run_dir),
            "checkpoint": ck, "best": best, "ga": cfg["ga"], "evaluation": cfg["evaluation"],
            "seed": cfg["seed"]}
