"""The backend layer without a cluster: gaitbot works without Ray, and says how to get it."""

import subprocess
import sys

import pytest

from gaitbot.evolve import backends
from gaitbot.evolve.backends import BackendError


def test_importing_gaitbot_does_not_import_ray():
    code = "import sys, gaitbot.evolve.backends, gaitbot.evolve.twin_backend; print('ray' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_the_ray_backend_without_ray_installed_says_how_to_install_it():
    code = ("import sys; sys.modules['ray'] = None\n"          # as if Ray were not installed
            "from gaitbot.evolve import backends\n"
            "try:\n    backends.get_backend('ray', address='127.0.0.1:6379')\n"
            "except backends.BackendError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "pip install 'gaitbot[ray]'" in out.stdout and "--backend local" in out.stdout


def test_the_local_backend_is_the_evaluator_itself():
    sentinel = object()
    assert backends.get_backend("local").evaluator(sentinel) is sentinel


@pytest.mark.parametrize("address, expected", [
    ("127.0.0.1:6379", ("127.0.0.1", 6379)),
    ("ray://127.0.0.1:10001", ("127.0.0.1", 10001)),
    ("[::1]:6379", ("::1", 6379)),
    ("localhost:1234", ("localhost", 1234)),
    ("headnode", ("headnode", None)),
])
def test_addresses_are_parsed(address, expected):
    assert backends._host_port(address) == expected


def test_a_bad_port_names_the_expected_form():
    with pytest.raises(BackendError, match=r"expected HOST:PORT"):
        backends._host_port("127.0.0.1:sixty")


class _CountingBackend:
    """A third backend, neither local nor Ray: the run entry points must treat it as any other."""

    name = "counting"

    def __init__(self):
        self.calls = 0

    def evaluator(self, local):
        backend = self

        class Counted:
            def __call__(self, genomes):
                backend.calls += 1
                return local(genomes)

            def reuse_scope(self, genomes):
                return local.reuse_scope(genomes)

            def score_rows(self, genomes, rows):
                backend.calls += 1
                return local.score_rows(genomes, rows)

        return Counted()

    def close(self):
        pass


def test_any_backend_runs_and_resumes_a_run_with_the_local_history(tmp_path):
    common = {"model": "thesis-1", "seed": 3, "duration_s": 1.0, "plot_every": 0, "nthread": 1}
    backends.evolve(out=tmp_path / "local", generations=3, **common)
    counting = _CountingBackend()
    backends.evolve(out=tmp_path / "other", backend=counting, generations=2, **common)
    after_two = counting.calls
    backends.resume(tmp_path / "other", backend=counting, generations=3, nthread=1, plot_every=0)
    assert after_two == 2 and counting.calls == 3   # every generation scored on the backend given
    def scores(run):  # history.csv less its wall-clock columns (elapsed_s, evaluate_s)
        return [line.split(",")[:6] for line in (tmp_path / run / "history.csv").read_text().splitlines()]

    assert scores("other") == scores("local")
    assert (tmp_path / "other" / "lineage.jsonl").read_bytes() == (tmp_path / "local" / "lineage.jsonl").read_bytes()
    # the run folder's name is in best.json's provenance
    best = (tmp_path / "other" / "best.json").read_text().replace('"other"', '"local"')
    assert best == (tmp_path / "local" / "best.json").read_text()
