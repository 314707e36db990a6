#!/usr/bin/env bash
# Install gaitbot into .venv from requirements.lock: the exact versions (hash-checked) that CI
# and the committed results use, so a fresh clone replays every committed gait to its recorded
# number. Then gaitbot itself, editable, without touching those pins.
# Usage: bash scripts/install.sh   (PYTHON=python3.11 to choose the interpreter)
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON="${PYTHON:-}"
if [ -z "$PYTHON" ]; then
  for p in python3.11 python3; do command -v "$p" >/dev/null && { PYTHON="$p"; break; }; done
fi
if [ -z "$PYTHON" ]; then
  echo "error: no python3 found; install CPython 3.11 (apt-get install python3 python3-venv)" >&2
  exit 1
fi
pyver="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
if [ "$pyver" != "3.11" ]; then
  echo "warning: requirements.lock is made for CPython 3.11, this is $pyver: the install may fail or " \
       "replays may differ from the recorded results; PYTHON=python3.11 bash scripts/install.sh" >&2
fi
if [ ! -x .venv/bin/python ]; then
  "$PYTHON" -m venv .venv 2>/dev/null || {
    echo "error: could not create .venv ($PYTHON -m venv failed); install the venv module: apt-get install python3-venv" >&2
    exit 1
  }
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --require-hashes -r requirements.lock
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
