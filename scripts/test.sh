#!/usr/bin/env bash
# The whole test suite, from a fresh clone on a fresh machine: installs what it needs, then runs
# the Python tests (pytest) and the firmware tests (host unit tests with ctest, AVR build, simavr).
# Usage: bash scripts/test.sh [extra pytest args]
set -euo pipefail
cd "$(dirname "$0")/.."

# Debian packages: the AVR toolchain and simavr for firmware/, OSMesa for offscreen rendering.
APT_PKGS="gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev cmake libcmocka-dev pkg-config libosmesa6 ffmpeg"
missing=""
for p in $APT_PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  if [ "$(id -u)" = 0 ]; then sudo=""; elif command -v sudo >/dev/null; then sudo="sudo"; else
    echo "error: missing Debian packages:$missing; install them as root: apt-get install$missing" >&2
    exit 1
  fi
  echo "installing Debian packages:$missing"
  $sudo apt-get update -qq && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
fi

# Python: .venv from requirements.lock (exact, hash-checked versions: the ones the committed
# results were recorded with), gaitbot editable on top.
bash scripts/install.sh

# Firmware host tests, AVR build and simavr tests (skipped with a message if firmware/ has no build yet).
if [ -f firmware/Makefile ]; then
  make -C firmware test
fi

# Lint: ruff, configured in pyproject.toml (pyflakes, pycodestyle, import order, bugbear).
.venv/bin/ruff check gaitbot tests benchmarks firmware scripts

export MUJOCO_GL="${MUJOCO_GL:-osmesa}" PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-osmesa}"
exec .venv/bin/python -m pytest "$@"
