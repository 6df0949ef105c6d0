#!/usr/bin/env bash
# Install everything the test suite needs on a fresh machine, then run it.
# Used as-is by .ci/run; the README's test command.
set -euo pipefail
cd "$(dirname "$0")/.."
export PIP_DISABLE_PIP_VERSION_CHECK=1 OMP_NUM_THREADS=1 MUJOCO_GL=egl

# torch first: a bare `torch` requirement would pull a multi-GB CUDA build.
python -m pip install -q torch==2.13.0
python -m pip install -q -e ".[test]"

# Browser tests use Debian's Chromium and ChromeDriver (no browser downloads).
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -q && apt-get install -y -q chromium chromium-driver
  else
    echo "note: chromium/chromium-driver missing and not root: browser tests will be skipped" >&2
  fi
fi
# The web console's front-end dependencies (onnxruntime-web), pinned by its lock file.
npm ci --prefix jenkins_env/console --no-audit --no-fund --ignore-scripts

ruff check .
ruff format --check .
python -m pytest -q "$@"
