#!/usr/bin/env bash
# Builds the suite (release) and runs bench; arguments go to bench. With none, it times
# the best variant there is on the paper's setup (8,000,000 particles). Does its own set-up
# on a fresh Debian 12 machine.
#
#   scripts/bench.sh                                  the main job
#   scripts/bench.sh --variant=all --csv=out.csv      every variant, tidy CSV
#   scripts/bench.sh --help                           all options
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh >&2
cmake --preset release >/dev/null
cmake --build --preset release >&2
exec build/release/bench/bench "$@"
