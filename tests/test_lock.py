"""requirements.lock agrees with pyproject.toml, and this environment is the lock (issue 13).

pyproject.toml keeps ranges for people who install gaitbot as a library; the lock pins the
exact set the README, CI and the committed results use. If someone edits a range (or adds a
dependency) without ``bash scripts/lock.sh``, or runs the suite outside the locked venv, this
fails naming the package.
"""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

import pytest
import tomllib
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([^\s;\\]+)")
# where the lock is made for (scripts/lock.sh: --python-version 3.11 --python-platform x86_64-linux)
LOCK_ENV = {"python_version": "3.11", "python_full_version": "3.11.7", "sys_platform": "linux",
            "platform_system": "Linux", "platform_machine": "x86_64", "os_name": "posix",
            "implementation_name": "cpython", "platform_python_implementation": "CPython"}


def _pins() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text(encoding="utf-8").splitlines():
        m = PIN.match(line)
        if m:
            pins[canonicalize_name(m.group(1))] = m.group(2)
    return pins


def _requirements() -> list[Requirement]:
    with open(ROOT / "pyproject.toml", "rb") as f:
        py = tomllib.load(f)
    extras = py["project"]["optional-dependencies"]
    texts = [*py["project"]["dependencies"], *py["build-system"]["requires"],
             *(r for reqs in extras.values() for r in reqs)]  # scripts/lock.sh: --all-extras
    return [Requirement(t) for t in texts]


def test_every_pin_has_hashes_and_the_header_names_the_command():
    text = LOCK.read_text(encoding="utf-8")
    assert "bash scripts/lock.sh" in text.splitlines()[1]
    blocks = re.split(r"\n(?=[A-Za-z0-9_.\-]+==)", text)
    pinned = [b for b in blocks if PIN.match(b)]
    assert len(pinned) == len(_pins()) > 10
    assert all("--hash=sha256:" in b for b in pinned), [b.split()[0] for b in pinned if "--hash" not in b]


@pytest.mark.parametrize("req", _requirements(), ids=str)
def test_pyproject_requirement_is_pinned_within_its_range(req):
    if req.marker is not None and not req.marker.evaluate(LOCK_ENV):
        return  # not for the locked Python (e.g. tomli below 3.11)
    pins = _pins()
    name = canonicalize_name(req.name)
    assert name in pins, f"{req.name} is in pyproject.toml but not in requirements.lock: bash scripts/lock.sh"
    assert req.specifier.contains(pins[name], prereleases=True), (
        f"requirements.lock pins {req.name}=={pins[name]}, outside pyproject.toml's {req}: bash scripts/lock.sh")


def test_this_environment_is_the_lock():
    """The suite's recorded numbers hold only under the locked versions."""
    if sys.version_info[:2] != (3, 11):
        pytest.fail(f"the lock is for CPython 3.11, this is {sys.version.split()[0]}: "
                    "PYTHON=python3.11 bash scripts/install.sh")
    wrong = []
    for name, version in _pins().items():
        try:
            have = metadata.version(name)
        except metadata.PackageNotFoundError:
            wrong.append(f"{name} missing (lock: {version})")
            continue
        if have != version:
            wrong.append(f"{name} {have} (lock: {version})")
    assert not wrong, f"not the locked environment: {', '.join(wrong)}; run bash scripts/install.sh"
