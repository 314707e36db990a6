"""The ray backend on a real Ray cluster on loopback: same history as the local backend,
whatever the chunking; a worker killed mid-generation changes nothing; a killed driver
resumes from its checkpoint; a sweep runs each run as its own task and resumes; an
unreachable cluster is one line naming the address.

The cluster (``scripts/ray-cluster.sh``: a head on 127.0.0.1 with 2 CPUs, i.e. two Ray
worker processes) is started once for the module and stopped at the end. Skipped only
when Ray is not installed (``pip install 'gaitbot[ray]'``); CI installs it.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # before Ray is imported: stay on loopback
pytest.importorskip("ray", reason="Ray is not installed: pip install 'gaitbot[ray]' to test the ray backend")

sys.path.insert(0, str(Path(__file__).parent))
from ray_cluster_helpers import busy_workers, cluster_env, deterministic_part, free_port, start_cluster, stop_cluster  # noqa: E402

from gaitbot.evolve import backends, experiment, read_history, twin_backend  # noqa: E402
from gaitbot.evolve.backends import BackendError, RayBackend  # noqa: E402

DURATION_S = 0.5  # short simulated time: the machinery is the same as for 20 s


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    dir_ = tmp_path_factory.mktemp("raycluster")
    env = cluster_env()
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_ADDRESS")}
    os.environ["RAY_AUTH_TOKEN"] = env["RAY_AUTH_TOKEN"]   # this process is the driver
    os.environ.pop("RAY_ADDRESS", None)
    try:
        address = start_cluster(dir_, free_port(), 2, env)
        yield {"address": address, "dir": dir_, "env": env}
    finally:
        import ray
        if ray.is_initialized():
            ray.shutdown()
        stop_cluster(dir_, env)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="module")
def backend(cluster):
    b = RayBackend(address=cluster["address"], chunk_agents=2)
    yield b
    b.close()


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    """A local run (threads in this process) that every ray run must equal."""
    d = tmp_path_factory.mktemp("local") / "run"
    twin_backend.evolve("thesis-2", out=d, seed=5, generations=4, duration_s=DURATION_S, nthread=2, plot_every=0)
    return deterministic_part(d)


def test_history_equals_the_local_backend_whatever_the_chunking(backend, local_reference, tmp_path):
    assert backend.cluster_cpus() == 2
    for chunk in (2, 7, 15):
        backend.chunk_agents = chunk
        d = tmp_path / f"chunk{chunk}"
        r = backends.evolve("thesis-2", out=d, backend=backend, seed=5, generations=4,
                            duration_s=DURATION_S, plot_every=0)
        assert r.complete
        assert deterministic_part(d) == local_reference, f"chunk_agents={chunk}"
    backend.chunk_agents = 2
    # the comparison can fail: another seed gives another history
    other = tmp_path / "other"
    backends.evolve("thesis-2", out=other, backend=backend, seed=6, generations=4, duration_s=DURATION_S,
                    plot_every=0)
    assert deterministic_part(other)["lineage"] != local_reference["lineage"]


def test_chunks_cover_every_agent_in_order(backend):
    backend.chunk_agents = None            # default: one chunk per cluster CPU
    assert backend.chunks(15) == [(0, 8), (8, 15)]
    backend.chunk_agents = 4
    assert backend.chunks(15) == [(0, 4), (4, 8), (8, 12), (12, 15)]
    backend.chunk_agents = 2


def test_a_worker_killed_mid_generation_changes_nothing(backend, cluster, local_reference, tmp_path):
    d = tmp_path / "killed"
    backend.chunk_agents = 3
    done = {}

    def go():
        done["result"] = backends.evolve("thesis-2", out=d, backend=backend, seed=5, generations=4,
                                         duration_s=DURATION_S, plot_every=0)

    t = threading.Thread(target=go)
    t.start()
    killed = []
    deadline = time.monotonic() + 240
    while t.is_alive() and not killed and time.monotonic() < deadline:
        if len(read_history(d)) >= 1:      # past generation 0: kill a worker inside a later generation
            for pid in busy_workers(cluster["dir"], "evaluate_chunk"):
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                break
        time.sleep(0.002)
    t.join(timeout=300)
    backend.chunk_agents = 2
    assert killed, "no busy worker was seen to kill; the run ended first"
    assert not Path(f"/proc/{killed[0]}").exists() or "ray::" not in Path(f"/proc/{killed[0]}/cmdline").read_text(
        errors="replace")
    assert done["result"].complete
    assert deterministic_part(d) == local_reference


def test_a_killed_driver_resumes_from_its_checkpoint(backend, cluster, local_reference, tmp_path):
    d = tmp_path / "driver"
    code = ("import sys; from gaitbot.evolve import backends; "
            f"b = backends.RayBackend(address={cluster['address']!r}, chunk_agents=5); "
            f"backends.evolve('thesis-2', out={str(d)!r}, backend=b, seed=5, generations=4, "
            f"duration_s={DURATION_S}, plot_every=0)")
    env = dict(cluster["env"])
    p = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while p.poll() is None and len(read_history(d)) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert p.poll() is None, f"the driver ended before it could be killed: {p.stderr.read().decode()[-500:]}"
    p.kill()
    p.wait(timeout=60)
    assert len(read_history(d)) < 4
    r = backends.resume(d, backend=backend, plot_every=0)
    assert r.complete
    assert deterministic_part(d) == local_reference


def test_a_sweep_runs_each_run_as_a_task_and_resumes(backend, tmp_path):
    design = dict(models=("thesis-1", "thesis-3"), seeds=(0,), generations=3, duration_s=DURATION_S)
    ref = tmp_path / "ref"
    experiment.plan(ref, **design)
    assert experiment.run_experiment(ref, nthread=1, plot_every=0)

    out = tmp_path / "sweep"
    experiment.plan(out, **design)
    finished = experiment.run_dir_of(out, "thesis-1", 0)      # done before the sweep: must be skipped
    twin_backend.evolve("thesis-1", out=finished, seed=0, generations=3, duration_s=DURATION_S, nthread=1,
                        plot_every=0)
    partial = experiment.run_dir_of(out, "thesis-3", 0)       # one generation done: must be resumed
    twin_backend.evolve("thesis-3", out=partial, seed=0, generations=3, duration_s=DURATION_S, nthread=1,
                        plot_every=0, should_stop=lambda: True)
    assert len(read_history(partial)) == 1
    before = (finished / "history.csv").stat().st_mtime_ns
    ran = []
    assert backend.run_experiment(out, plot_every=0, on_run_done=ran.append)
    assert [(r["model"], r["seed"]) for r in ran] == [("thesis-3", 0)]
    assert (finished / "history.csv").stat().st_mtime_ns == before
    for model in design["models"]:
        assert deterministic_part(experiment.run_dir_of(out, model, 0)) == \
            deterministic_part(experiment.run_dir_of(ref, model, 0)), model
    def scores(summary_path):  # the summary's deterministic part (it also holds wall-time shares)
        summary = json.loads(summary_path.read_text())
        return summary["ranking_by_median"], {m: (v["best_at_compared"], v["best_upright"], v["generations_done"])
                                              for m, v in summary["models"].items()}

    assert scores(out / "summary.json") == scores(ref / "summary.json")
    assert not (out / backends.STOP_FILE).exists()


def test_an_unreachable_cluster_is_one_line_naming_the_address(cluster):
    port = free_port()       # nothing listens there
    with pytest.raises(BackendError) as err:
        RayBackend(address=f"127.0.0.1:{port}", connect_timeout_s=2)
    msg = str(err.value)
    assert f"127.0.0.1:{port}" in msg and "\n" not in msg and "cannot connect" in msg


def test_bad_backend_arguments_are_refused_with_the_fix():
    with pytest.raises(BackendError, match="choose one of local, ray"):
        backends.get_backend("dask")
    with pytest.raises(BackendError, match="--address: only with --backend ray"):
        backends.get_backend("local", address="127.0.0.1:6379")
    with pytest.raises(BackendError, match="HOST:PORT"):
        RayBackend(address="127.0.0.1:notaport")


def test_a_sweep_task_killed_mid_run_is_retried_and_resumes(backend, cluster, tmp_path):
    design = dict(models=("thesis-3",), seeds=(2,), generations=6, duration_s=DURATION_S)
    ref = tmp_path / "ref"
    experiment.plan(ref, **design)
    assert experiment.run_experiment(ref, nthread=1, plot_every=0)
    out = tmp_path / "sweep"
    experiment.plan(out, **design)
    rd = experiment.run_dir_of(out, "thesis-3", 2)
    done = {}
    t = threading.Thread(target=lambda: done.update(ok=backend.run_experiment(out, plot_every=0)))
    t.start()
    killed = []
    deadline = time.monotonic() + 240
    while t.is_alive() and not killed and time.monotonic() < deadline:
        if 2 <= len(read_history(rd)) < 6:
            for pid in busy_workers(cluster["dir"], "sweep_run"):
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
        time.sleep(0.005)
    t.join(timeout=300)
    assert killed, "no busy sweep task was seen to kill; the run ended first"
    assert done["ok"]
    assert deterministic_part(rd) == deterministic_part(experiment.run_dir_of(ref, "thesis-3", 2))


TRIALS = dict(fitness="walk", trials=3, randomize="default", rank="q25", damage={"disabled": ["fl_knee"]})


def test_randomized_trials_on_ray_equal_the_local_backend_whatever_the_chunking(backend, tmp_path):
    # the conditions depend on every genome of a generation: the driver draws them once and
    # ships each chunk its share, so any chunking gives the local run, bit for bit
    local = tmp_path / "local"
    twin_backend.evolve("thesis-2", out=local, seed=5, generations=3, duration_s=DURATION_S, nthread=2,
                        plot_every=0, **TRIALS)
    ref = deterministic_part(local)
    assert '"conditions_key"' in ref["lineage"].decode()
    for chunk in (2, 7):
        backend.chunk_agents = chunk
        d = tmp_path / f"chunk{chunk}"
        r = backends.evolve("thesis-2", out=d, backend=backend, seed=5, generations=3, duration_s=DURATION_S,
                            plot_every=0, **TRIALS)
        assert r.complete
        assert deterministic_part(d) == ref, f"chunk_agents={chunk}"
    # resumed on ray (extended by a generation) = resumed locally
    twin_backend.resume(local, generations=4, nthread=2, plot_every=0)
    backends.resume(tmp_path / "chunk7", backend=backend, generations=4, plot_every=0)
    assert deterministic_part(tmp_path / "chunk7") == deterministic_part(local)
    backend.chunk_agents = 2
    # --noise: each agent's own conditions (and the walk terms sampled at all of them)
    noisy = dict(fitness="walk", trials=2, noise=True)
    twin_backend.evolve("thesis-2", out=tmp_path / "nl", seed=5, generations=2, duration_s=DURATION_S,
                        nthread=2, plot_every=0, **noisy)
    backends.evolve("thesis-2", out=tmp_path / "nr", backend=backend, seed=5, generations=2,
                    duration_s=DURATION_S, plot_every=0, **noisy)
    assert deterministic_part(tmp_path / "nr") == deterministic_part(tmp_path / "nl")
    # the comparison can fail: other conditions (another seed) give another run
    backends.evolve("thesis-2", out=tmp_path / "other", backend=backend, seed=6, generations=3,
                    duration_s=DURATION_S, plot_every=0, **TRIALS)
    assert deterministic_part(tmp_path / "other")["lineage"] != ref["lineage"]


def test_known_scores_on_ray_give_the_local_reevaluating_run(backend, tmp_path):
    # Ray simulates only the unknown agents (score_rows), plain and randomized, and the run is
    # the one a local run that simulates everyone gives
    backend.chunk_agents = 2
    for name, kw in (("plain", {}), ("randomized", TRIALS)):
        sims = []
        backends.evolve("thesis-2", out=tmp_path / f"ray-{name}", backend=backend, seed=5, generations=4,
                        duration_s=DURATION_S, plot_every=0, on_generation=lambda s, sims=sims: sims.append(s.simulated), **kw)
        twin_backend.evolve("thesis-2", out=tmp_path / f"all-{name}", seed=5, generations=4, duration_s=DURATION_S,
                            nthread=2, plot_every=0, reevaluate=True, **kw)
        got, ref = (deterministic_part(tmp_path / f"{w}-{name}") for w in ("ray", "all"))
        for part in (got, ref):
            part["checkpoint"].pop("known")
        assert got == ref, name
        assert sims[0] == 15 and min(sims) < 15, name


def gaitbot_cli(*args, env):
    return subprocess.run([sys.executable, "-m", "gaitbot", *map(str, args)], capture_output=True, text=True,
                          env=env, timeout=300)


def test_the_command_line_gives_the_local_history_on_ray(cluster, tmp_path):
    common = ("evolve", "--model", "thesis-1", "--generations", "3", "--duration", DURATION_S, "--seed", 4,
              "--plot-every", 0)
    on_ray = gaitbot_cli(*common, "--backend", "ray", "--address", cluster["address"], "--out", tmp_path / "ray",
                         env=cluster["env"])
    assert on_ray.returncode == 0, on_ray.stderr
    local = gaitbot_cli(*common, "--threads", 1, "--out", tmp_path / "local", env=cluster["env"])
    assert local.returncode == 0, local.stderr
    assert deterministic_part(tmp_path / "ray") == deterministic_part(tmp_path / "local")


def test_the_command_line_runs_randomized_trials_on_ray(cluster, tmp_path):
    common = ("evolve", "--model", "thesis-1", "--generations", "2", "--duration", DURATION_S, "--seed", 4,
              "--plot-every", 0, "--no-render", "--trials", 2, "--randomize", "default", "--lock", "fl_knee=200")
    on_ray = gaitbot_cli(*common, "--backend", "ray", "--address", cluster["address"], "--out", tmp_path / "ray",
                         env=cluster["env"])
    assert on_ray.returncode == 0, on_ray.stderr
    local = gaitbot_cli(*common, "--threads", 1, "--out", tmp_path / "local", env=cluster["env"])
    assert local.returncode == 0, local.stderr
    assert deterministic_part(tmp_path / "ray") == deterministic_part(tmp_path / "local")
    # and the ray run's best.json replays to its recorded fitness
    sim = gaitbot_cli("simulate", tmp_path / "ray" / "best.json", "--json", env=cluster["env"])
    assert sim.returncode == 0, sim.stderr
    assert json.loads(sim.stdout)["fitness"] == json.loads((tmp_path / "ray" / "best.json").read_text())["fitness"]


def test_the_command_line_names_an_unreachable_address_and_makes_no_folder(cluster, tmp_path):
    address = f"127.0.0.1:{free_port()}"
    out = gaitbot_cli("evolve", "--backend", "ray", "--address", address, "--out", tmp_path / "run",
                      env=cluster["env"])
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and address in lines[0] and "cannot connect" in lines[0]
    assert not (tmp_path / "run").exists()


def test_transfer_on_ray_equals_the_local_figure_whatever_the_chunking(backend):
    """``gaitbot transfer --backend ray``: the suite cut into chunks (sensor noise seeded by each
    condition's index, block edges from the whole suite's latencies) gives the local figure."""
    from gaitbot.gait import Gait
    from gaitbot.twin.transfer import transfer

    gait = Gait.load(Path(__file__).resolve().parents[2] / "docs" / "results" / "thesis" / "thesis-1" / "seed1"
                     / "best.json")
    kw = dict(samples=3, seed=2, duration_s=2.0)
    local = transfer("thesis-1", gait, nthread=2, **kw).to_dict()
    assert any(s["noise_deg"] > 0 for s in local["samples"])  # the noisy conditions are in the chunks
    for chunk in (4, 11):
        backend.chunk_agents = chunk
        runner = backend.transfer_runner("thesis-1", gait, servo_params=None, duration_s=2.0, seed=2)
        assert transfer("thesis-1", gait, run_chunks=runner, **kw).to_dict() == local, chunk
