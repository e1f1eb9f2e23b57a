#!/usr/bin/env bash
# tools/test.sh: set up, then build and run every test (CTest).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
ctest --test-dir build --output-on-failure -j "$(nproc)" "$@"
