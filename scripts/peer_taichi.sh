#!/usr/bin/env bash
# The Taichi peer (scripts/peer_taichi.py): the benchmark's MLS-MPM step as an idiomatic
# Taichi program on Taichi's CPU backend, at 1 thread and at all threads, written as rows
# of bench's CSV (impl "peer") to results/peer-taichi.csv. Optional: nothing in the build
# or the tests needs it, and scripts/reproduce-results.sh runs it only with MPM_PEER=1.
#
#   scripts/peer_taichi.sh [peer_taichi.py options, e.g. --threads=1,2 --cells=50 --csv=FILE]
#
# Makes (once) the virtual environment .venv-peer/ and installs Taichi from PyPI into it
# (TAICHI_VERSION, default the version the committed results used; MPM_PEER_VENV names
# another folder). Build the project first (cmake --build --preset release) so that the
# Taichi program is checked against ref-mls through build/release/bench/simulate; without
# that binary it is checked against tests/mpm_reference.py. The useful FLOPs come from
# results/bench-1thread.csv where that file exists.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${MPM_PEER_VENV:-.venv-peer}
version=${TAICHI_VERSION:-1.7.4}
python=${PYTHON:-python3}

if [ ! -x "$venv/bin/python" ]; then
  echo "peer_taichi.sh: creating the virtual environment $venv ($python -m venv)" >&2
  if ! "$python" -m venv "$venv"; then
    echo "peer_taichi.sh: error: could not create $venv with $python; on Debian: apt-get install python3-venv" >&2
    exit 1
  fi
fi
if ! "$venv/bin/python" -c "import taichi, sys; sys.exit(taichi.__version__ != tuple(map(int, '$version'.split('.'))))" \
    >/dev/null 2>&1; then
  echo "peer_taichi.sh: installing taichi==$version from PyPI into $venv (pip install)" >&2
  if ! "$venv/bin/python" -m pip install --disable-pip-version-check --quiet "taichi==$version"; then
    pyver=$("$venv/bin/python" -c 'import platform; print(platform.python_version())')
    echo "peer_taichi.sh: error: pip could not install taichi==$version: PyPI is unreachable, or it has no" \
         "taichi $version wheel for Python $pyver on $(uname -m) (Taichi 1.7 ships wheels for CPython 3.8-3.12 on" \
         "x86_64 and aarch64 Linux); set TAICHI_VERSION or PYTHON=python3.X and try again" >&2
    exit 1
  fi
fi
echo "peer_taichi.sh: $("$venv/bin/python" -m pip show taichi 2>/dev/null | awk '/^Version/ {print "taichi " $2}') in $venv" >&2
flops=()
[ -f results/bench-1thread.csv ] && flops=(--flops-from=results/bench-1thread.csv)
echo "peer_taichi.sh: running scripts/peer_taichi.py ${flops[*]} $*" >&2
exec "$venv/bin/python" scripts/peer_taichi.py "${flops[@]}" "$@"
