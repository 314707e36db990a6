"""Under CI=true a skipped test fails (tests/conftest.py): CI must not lose a package silently."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
CASES = '''
import pytest

def test_skipped_inside():
    pytest.skip("ffmpeg is not installed")

@pytest.mark.skipif(True, reason="no OpenGL for offscreen rendering")
def test_skipped_by_mark():
    pass

def test_passes():
    pass
'''
MODULE_SKIP = 'import pytest\npytest.importorskip("no_such_module_gaitbot", reason="Ray is not installed")\n'


def _run(tmp_path: Path, ci: str | None) -> subprocess.CompletedProcess:
    (tmp_path / "test_cases.py").write_text(CASES)
    (tmp_path / "test_module_skip.py").write_text(MODULE_SKIP)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")])
    if ci is not None:
        env["CI"] = ci
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "conftest", "-p", "no:cacheprovider",
                           "--continue-on-collection-errors", "--rootdir", str(tmp_path), str(tmp_path)], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)


def test_a_skip_fails_under_ci(tmp_path):
    p = _run(tmp_path, "true")
    assert p.returncode != 0, p.stdout
    summary = p.stdout.strip().splitlines()[-1]
    # the skip in the body fails, the mark's (setup) and the module's (collection) are errors
    assert "1 failed, 1 passed, 2 errors" in summary and "skipped" not in summary, p.stdout
    for reason in ("ffmpeg is not installed", "no OpenGL", "Ray is not installed"):
        assert f"a skip is a failure here (install what the test needs): Skipped: {reason}" in p.stdout, reason


def test_a_skip_is_a_skip_on_a_developers_machine(tmp_path):
    p = _run(tmp_path, None)
    assert p.returncode == 0, p.stdout
    assert "1 passed, 3 skipped" in p.stdout, p.stdout
