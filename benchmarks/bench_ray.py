"""Ray backend vs local backend: evaluations per second and Ray's overhead per generation.

    .venv/bin/python benchmarks/bench_ray.py [--address HOST:PORT] [--duration S] [--repeats N]
                                             [--trials 1,8] [--model thesis-1]

Without --address it starts a loopback cluster with 2 CPUs (scripts/ray-cluster.sh) and
stops it at the end. One "generation" is 15 agents × K trials: for K > 1 the twin's robust
evaluation (``TwinEvaluator(trials=K, randomize="default")``, docs/beyond.md), K randomized
simulations per agent, 15·K per generation; K = 1 is the thesis's plain evaluation.

Measured per configuration (median of --repeats, runs interleaved so drifting load hits
all alike): the local backend on 1 and 2 threads (one batch, in a process of its own session, see
``LocalInSession``), and the ray
backend with 1 and 2 workers (1 worker: one task holding the whole generation; 2: the
generation split in 2 tasks). Printed: seconds per generation, evaluations per second,
Ray's overhead against local at the same core count, and each backend's speed-up from 1
to 2 cores; every result's bits are checked equal to the local backend's. The machine's 2
cores are shared with other work: the numbers are noisy. Run it under ``nice``.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


LOCAL_SERVER = """
import sys, time, numpy as np
from gaitbot.evolve.twin_backend import TwinEvaluator
k = int(sys.argv[4])
ev = TwinEvaluator(sys.argv[1], duration_s=float(sys.argv[2]), nthread=int(sys.argv[3]), trials=k,
                   randomize="default" if k > 1 else None)
for line in sys.stdin:
    n, seed = map(int, line.split())
    g = np.random.default_rng(seed).integers(0, 2, size=(n, ev.genome_bits), dtype=np.uint8)
    t, c = time.perf_counter(), time.process_time()
    f = ev(g).fitness
    print(time.perf_counter() - t, time.process_time() - c, f.tobytes().hex(), flush=True)
"""


def _stat(pid: str) -> list[str]:
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()


def cluster_cpu_s(cluster_dir: Path) -> float:
    """CPU seconds (user + system) used so far by every process of the cluster: the process
    group ray-cluster.sh recorded and everything below it (Ray's workers start their own)."""
    pgids = set((cluster_dir / "pgids").read_text().split())
    procs = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                procs[d.name] = _stat(d.name)
            except (OSError, IndexError):
                pass
    keep = {pid for pid, st in procs.items() if st[2] in pgids}
    grew = True
    while grew:
        more = {pid for pid, st in procs.items() if pid not in keep and st[1] in keep}
        keep |= more
        grew = bool(more)
    tick = os.sysconf("SC_CLK_TCK")
    return sum(int(procs[p][11]) + int(procs[p][12]) for p in keep) / tick  # utime, stime"""


class LocalInSession:
    """The local backend in a process of its own session, like the cluster's workers.

    Linux's autogroup scheduler shares the CPU equally between sessions, not processes, so
    a baseline in the benchmark's own session would compete on other terms than Ray's
    workers (which ``ray start`` puts in a session of their own): on a shared machine that
    alone moved the comparison by 25 %.
    """

    def __init__(self, model: str, duration_s: float, nthread: int, trials: int) -> None:
        import subprocess
        self.p = subprocess.Popen([sys.executable, "-c", LOCAL_SERVER, model, str(duration_s), str(nthread),
                                   str(trials)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, start_new_session=True)

    def __call__(self, n: int, seed: int) -> tuple[float, float, bytes]:
        self.p.stdin.write(f"{n} {seed}\n")
        self.p.stdin.flush()
        t, cpu, hexbits = self.p.stdout.readline().split()
        return float(t), float(cpu), bytes.fromhex(hexbits)

    def close(self) -> None:
        self.p.stdin.close()
        self.p.wait(timeout=60)


class RayTimed:
    """The ray backend with ``workers`` chunks per generation; CPU = driver + whole cluster."""

    def __init__(self, remote, backend, workers: int, cluster_dir: Path | None) -> None:
        self.remote, self.backend, self.workers, self.cluster_dir = remote, backend, workers, cluster_dir

    def __call__(self, n: int, seed: int) -> tuple[float, float, bytes]:
        g = np.random.default_rng(seed).integers(0, 2, size=(n, self.remote.local.genome_bits), dtype=np.uint8)
        self.backend.chunk_agents = -(-n // self.workers)
        c0 = cluster_cpu_s(self.cluster_dir) if self.cluster_dir else math.nan
        t, c = time.perf_counter(), time.process_time()
        f = self.remote(g).fitness
        t, c = time.perf_counter() - t, time.process_time() - c
        c1 = cluster_cpu_s(self.cluster_dir) if self.cluster_dir else math.nan
        return t, c + c1 - c0, f.tobytes()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--address", default=None, help="use this running cluster (2 CPUs expected)")
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per evaluation (default 5)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trials", default="1,8", help="K values, comma-separated (default 1,8)")
    ap.add_argument("--model", default="thesis-1")
    args = ap.parse_args(argv)

    sys.path.insert(0, str(REPO / "tests" / "ray"))
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    from ray_cluster_helpers import cluster_env, free_port, start_cluster, stop_cluster

    from gaitbot.evolve.backends import RayBackend
    from gaitbot.evolve.twin_backend import TwinEvaluator

    cluster_dir = None
    env = None
    address = args.address
    if address is None:
        cluster_dir = Path(tempfile.mkdtemp(prefix="bench-ray-"))
        env = cluster_env()
        os.environ["RAY_AUTH_TOKEN"] = env["RAY_AUTH_TOKEN"]
        t = time.perf_counter()
        address = start_cluster(cluster_dir, free_port(), 2, env)
        print(f"started a loopback cluster at {address} with 2 CPUs in {time.perf_counter() - t:.1f} s")
    try:
        t = time.perf_counter()
        backend = RayBackend(address=address)
        print(f"driver joined in {time.perf_counter() - t:.2f} s; cluster CPUs: {backend.cluster_cpus()}")
        rows = []
        for k in (int(x) for x in args.trials.split(",")):
            local1 = TwinEvaluator(args.model, duration_s=args.duration, nthread=1, trials=k,
                                   randomize="default" if k > 1 else None)
            remote = backend.evaluator(local1)
            configs = {"local 1": LocalInSession(args.model, args.duration, 1, k),
                       "ray 1": RayTimed(remote, backend, 1, cluster_dir),
                       "local 2": LocalInSession(args.model, args.duration, 2, k),
                       "ray 2": RayTimed(remote, backend, 2, cluster_dir)}
            n, sims = 15, 15 * k       # agents; simulations per generation
            cold = {}
            for name, fn in configs.items():  # warm-up: the workers build their model here (once)
                cold[name], _, bits = fn(n, k)
                if name == "local 1":
                    base = bits
                assert bits == base, f"{name}: results differ from local 1"
            times = {name: [] for name in configs}
            cpus = {name: [] for name in configs}
            for _ in range(args.repeats):
                for name, fn in configs.items():
                    t, cpu, bits = fn(n, k)
                    assert bits == base, f"{name}: results differ from local 1"
                    times[name].append(t)
                    cpus[name].append(cpu)
            med = {name: statistics.median(v) for name, v in times.items()}
            cpu = {name: statistics.median(v) for name, v in cpus.items()}
            print(f"\nK={k}: {n} agents x {k} trial(s) = {sims} simulations of {args.duration:g} s per generation "
                  f"(median of {args.repeats}; first call: "
                  + ", ".join(f"{name} {cold[name]:.2f} s" for name in configs) + ")")
            print(f"  {'backend':<10}{'s/gen':>9}{'sims/s':>10}{'wall vs local':>24}"
                  f"{'CPU s/gen':>11}{'CPU vs local':>24}")
            for name in configs:
                cores = name.split()[1]
                lw, lc = med[f"local {cores}"], cpu[f"local {cores}"]
                wall = f"{(med[name] / lw - 1) * 100:+.1f} % ({med[name] - lw:+.3f} s)" if name[0] == "r" else ""
                cpux = f"{(cpu[name] / lc - 1) * 100:+.1f} % ({cpu[name] - lc:+.3f} s)" if name[0] == "r" else ""
                print(f"  {name:<10}{med[name]:>9.3f}{sims / med[name]:>10.1f}{wall:>24}{cpu[name]:>11.3f}{cpux:>24}")
            for kind in ("local", "ray"):
                print(f"  {kind}: 2 cores / 1 core speed-up ×{med[f'{kind} 1'] / med[f'{kind} 2']:.2f}")
            rows.append((k, sims, med))
            for fn in configs.values():
                if isinstance(fn, LocalInSession):
                    fn.close()
        print("\nresults identical bit for bit across all backends and worker counts: yes (checked above)")
        backend.close()
    finally:
        if cluster_dir is not None:
            import ray
            if ray.is_initialized():
                ray.shutdown()
            stop_cluster(cluster_dir, env)
    return 0


if __name__ == "__main__":
    sys.exit(main())
