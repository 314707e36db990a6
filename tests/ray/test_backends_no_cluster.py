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
