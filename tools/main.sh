#!/usr/bin/env bash
# tools/main.sh: set up, then run the main job on the project's own default inputs.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
build/tools/terravol sim "$@"
