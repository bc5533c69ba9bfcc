#!/usr/bin/env bash
# Builds the suite (release) and runs scripts/accuracy.py: the accuracy knobs (scheme,
# kernel order, precision, dt, dx, particles per cell) swept over problems with known
# answers, each run's error and time in results/accuracy.csv (about 3 minutes on a 2-core
# machine). Arguments go to accuracy.py. Does its own set-up on a fresh Debian 12 machine.
#
#   scripts/accuracy.sh                          the full sweep into results/accuracy.csv
#   scripts/accuracy.sh --quick --out=/tmp/a.csv a handful of small runs
#   scripts/accuracy.sh --help                   all options
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh >&2
cmake --preset release >/dev/null
cmake --build --preset release >&2
exec scripts/accuracy.py "$@"
