#!/usr/bin/env bash
# Install gaitbot into .venv from requirements.lock: the exact versions (hash-checked) that CI
# and the committed results use, so a fresh clone replays every committed gait to its recorded
# number. Then gaitbot itself, editable, without touching those pins.
# Then it checks what pictures need (OSMesa or EGL for offscreen OpenGL, ffmpeg for .mp4): as
# root it installs the missing Debian packages (libosmesa6, ffmpeg), as scripts/test.sh does;
# otherwise it says which to install. gaitbot works without them, leaving pictures out.
# It says each step as it goes (the locked packages take about 3 min on a fresh machine).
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
  echo "[1/4] creating .venv with $PYTHON ($pyver)"
  "$PYTHON" -m venv .venv 2>/dev/null || {
    echo "error: could not create .venv ($PYTHON -m venv failed); install the venv module: apt-get install python3-venv" >&2
    exit 1
  }
else
  echo "[1/4] .venv exists ($(.venv/bin/python -V 2>&1))"
fi
total="$(grep -c '^[A-Za-z0-9].*==' requirements.lock)"
echo "[2/4] the $total locked packages, hash-checked (about 3 min on a fresh machine, seconds when cached)"
.venv/bin/python -m pip install --disable-pip-version-check --require-hashes -r requirements.lock 2>&1 \
  | bash scripts/pip_progress.sh "$total"
echo "[3/4] gaitbot itself, editable"
.venv/bin/python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .

# Pictures (videos, strips, report figures of frames): offscreen OpenGL and ffmpeg.
missing=""
# the library search gaitbot's renderer makes (gaitbot/twin/render/gl.py: OSMesa, else EGL)
.venv/bin/python -c "import ctypes.util as u, sys; sys.exit(not (u.find_library('OSMesa') or u.find_library('EGL')))" \
  || missing="libosmesa6"
command -v ffmpeg >/dev/null || missing="$missing ffmpeg"
missing="${missing# }"
if [ -z "$missing" ]; then
  echo "[4/4] pictures: OpenGL and ffmpeg found"
elif [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  echo "[4/4] pictures: installing Debian packages: $missing"
  apt-get update -qq && env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null \
    || echo "warning: apt-get could not install $missing; gaitbot runs without pictures and says so once" >&2
else
  echo "[4/4] pictures: videos need $missing (gaitbot runs without them and says so once); " \
       "install with: sudo apt-get install $missing"
fi
echo "done: run gaitbot as .venv/bin/gaitbot (or 'source .venv/bin/activate', then gaitbot)"
