#!/usr/bin/env bash
# Builds calbench (warnings as errors) and runs the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash apps/setup.sh
cmake --workflow --preset ci
