#!/usr/bin/env bash
# Builds the suite (release) and runs scripts/effects.py: the benchmark scene, then one
# material or effect at a time (each model, gravity off, boundary, plane and sphere
# colliders, damping, and the lazy grid update), timed by bench --scene at 1 thread with
# interleaved rounds; writes results/effects.csv, .md, .png and the README table (26
# minutes on the shared 2-core machine of the committed run, most of it in the snow and
# sand steps). Arguments go to effects.py. Does its own set-up on a
# fresh Debian 12 machine.
#
#   scripts/effects.sh                                   the full sweep, README table too
#   scripts/effects.sh --cells=10 --rounds=1 --out=/tmp/e.csv   a quick one
#   scripts/effects.sh --help                            all options
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh >&2
cmake --preset release >/dev/null
cmake --build --preset release --target bench >&2
if [ "$#" -eq 0 ]; then set -- --readme=README.md; fi
exec scripts/effects.py "$@"
