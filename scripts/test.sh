#!/usr/bin/env bash
# Builds the suite and runs every test (GoogleTest through ctest, plus the command-line and
# independent-physics checks). Does its own set-up on a fresh Debian 12 machine.
#
#   scripts/test.sh             release build (build/release)
#   scripts/test.sh --sanitize  address + undefined-behaviour sanitizer build (build/sanitize)
set -euo pipefail
cd "$(dirname "$0")/.."

preset=release
case "${1:-}" in
  "") ;;
  --sanitize) preset=sanitize ;;
  -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
  *) echo "test.sh: unknown option '$1' (valid: --sanitize)" >&2; exit 2 ;;
esac

scripts/install-deps.sh
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
ctest --preset "$preset"
