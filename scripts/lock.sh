#!/usr/bin/env bash
# Regenerate requirements.lock, the exact dependency set the README, CI and the committed
# results use, from pyproject.toml (dependencies, every extra, and the build
# backend of [build-system]), with a hash for every file of every pinned version.
#
#   bash scripts/lock.sh                         # re-resolve, keeping every pin that still fits
#   bash scripts/lock.sh --upgrade-package mujoco  # bump one package (then re-record, see docs/DEVELOPING.md)
#   bash scripts/lock.sh --upgrade               # bump everything
#
# The lock is for CPython 3.11 on Linux x86_64 (this project's machines and CI). It is made
# with uv (pinned below, installed into build/lock-tools); it is installed with plain pip.
set -euo pipefail
cd "$(dirname "$0")/.."
UV_VERSION=0.13.15
tools=build/lock-tools
if [ ! -x "$tools/bin/uv" ] || [ "$("$tools/bin/uv" --version | cut -d' ' -f2)" != "$UV_VERSION" ]; then
  python3 -m venv "$tools"
  "$tools/bin/pip" install -q "uv==$UV_VERSION"
fi
# [build-system].requires, read from pyproject.toml (one source), as a requirements file
python3 - > build/lock-build-system.in <<'PY'
import tomllib
with open("pyproject.toml", "rb") as f:
    print("\n".join(tomllib.load(f)["build-system"]["requires"]))
PY
"$tools/bin/uv" pip compile pyproject.toml build/lock-build-system.in \
  --all-extras --generate-hashes \
  --python-version 3.11 --python-platform x86_64-unknown-linux-gnu \
  --custom-compile-command "bash scripts/lock.sh" \
  --quiet -o requirements.lock "$@"
echo "wrote requirements.lock; now re-record the committed results: .venv/bin/gaitbot rerecord docs/results"
