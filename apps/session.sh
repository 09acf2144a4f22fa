#!/usr/bin/env bash
# The main job: builds calbench and runs the full simulated bench session.
# Every run writes a new folder session/<UTC time>/ with the rendered images,
# ground truth, calibration documents and the report; nothing older is touched.
set -euo pipefail
cd "$(dirname "$0")/.."
bash apps/setup.sh
cmake --preset ci >/dev/null
cmake --build --preset ci --target calbench-session
./build/ci/apps/calbench-session/calbench-session \
  --fixtures fixtures --out "session/$(date -u +%Y%m%dT%H%M%SZ)" "$@"
