#!/usr/bin/env bash
# tools/test.sh: set up, then build and run every test (CTest); then the vector kernels' tests
# once more from a Debug (-O0) build, where nothing is inlined unless the code says so (their
# instruction-set variants must not call helpers compiled for another target).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
ctest --test-dir build --output-on-failure -j "$(nproc)" "$@"
cmake -S . -B build-debug -DCMAKE_BUILD_TYPE=Debug >/dev/null
cmake --build build-debug -j "$(nproc)" --target test_engine_contact test_engine_slice test_tire_force >/dev/null
ctest --test-dir build-debug --output-on-failure -R '^(test_engine_contact|test_engine_slice|test_tire_force)$'
