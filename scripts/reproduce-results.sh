#!/usr/bin/env bash
# Re-makes the committed results on this machine: every variant on the paper's setup
# (8,000,000 particles, lattice) at one thread, the threaded ones at two threads, the
# blocked and dense float variants on jittered and shuffled particles, and the README's
# tables from those CSVs. Then the paper's claims (claims.py), the plots and
# results/NOTES.md. Takes about an hour on 2 cores (the PolyPIC and reference rungs are
# slow at 8M particles); run it on an otherwise idle machine.
#
# The Taichi peer (scripts/peer_taichi.sh: installs Taichi from PyPI into .venv-peer/, about
# 2 more minutes) runs only when asked: MPM_PEER=1 scripts/reproduce-results.sh, or
# scripts/reproduce-results.sh --peer. Without it the table and the ladder plot still show
# the committed results/peer-taichi.csv where it exists.
#
# Committed results must come from a quiet machine and a clean tree: every bench run is
# given --require-quiet (it fails, writing nothing, when other processes took more than a
# tenth of a core while it timed), and a tree with uncommitted changes is refused. The
# options --allow-noisy (keep a noisy run's results, marked NOISY in their quiet_note) and
# --allow-dirty (run from a dirty tree; the CSVs' git_revision then ends in -dirty) override.
set -euo pipefail
cd "$(dirname "$0")/.."
peer=${MPM_PEER:-0}
noisy=()
dirty=0
for arg in "$@"; do
  case $arg in
    --peer) peer=1 ;;
    --allow-noisy) noisy=(--allow-noisy) ;;
    --allow-dirty) dirty=1 ;;
    *) echo "reproduce-results.sh: unknown argument '$arg' (valid: --peer, --allow-noisy, --allow-dirty; or MPM_PEER=1 in the environment)" >&2; exit 2 ;;
  esac
done
if [ "$dirty" = 0 ] && [ -n "$(git status --porcelain --untracked-files=no 2>/dev/null)" ]; then
  echo "reproduce-results.sh: the tree has uncommitted changes (git status); commit them first, so that the results name the code they came from, or pass --allow-dirty" >&2
  exit 2
fi
scripts/install-deps.sh >&2
cmake --preset release >/dev/null
cmake --build --preset release >&2
bench=build/release/bench/bench
threaded=$($bench --list | awk 'NR > 1 && $8 == "tbb" && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
# The blocked and dense float SIMD variants of quadratic B-splines, for the arrangements
# (the scalar, auto-vectorized and baseline rungs are left out for time: their lattice rows
# are in bench-1thread.csv).
arranged=$($bench --list | awk 'NR > 1 && $3 == 2 && ($4 == "avx2" || $4 == "avx512") && ($5 == "blocked" || $5 == "dense") && $6 == "f32" && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
# 3 rounds of every variant (bench's repetitions are interleaved rounds) and 0.2 s of timed
# work per phase and round.
common=(--benchmark_color=false --benchmark_repetitions=3 --benchmark_min_time=0.2 --require-quiet "${noisy[@]}")
$bench "${common[@]}" --variant=all --threads=1 --csv=results/bench-1thread.csv 2>&1 | tee results/bench-1thread.log
$bench "${common[@]}" --variant="$threaded" --threads=2 --csv=results/bench-2threads.csv 2>&1 | tee results/bench-2threads.log
for a in jittered shuffled; do
  $bench "${common[@]}" --variant="$arranged" --arrangement=$a --threads=1 \
    --csv=results/bench-$a-1thread.csv 2>&1 | tee results/bench-$a-1thread.log
done
# Implicit MLS-MPM (results/IMPLICIT.md): the Hessian action and the backward-Euler step of
# the variants with implicit ops at 1 thread, the threaded one at 2, and the study on the
# stiff scene (results/implicit.csv, implicit.png).
$bench "${common[@]}" --variant=avx2-mls,ref-mls --hvp --implicit-steps=3 --threads=1 \
  --csv=results/implicit-bench-1thread.csv 2>&1 | tee results/implicit-bench-1thread.log
$bench "${common[@]}" --variant=avx2-mls --hvp --implicit-steps=3 --threads=2 \
  --csv=results/implicit-bench-2threads.csv 2>&1 | tee results/implicit-bench-2threads.log
scripts/implicit_bench_table.py results/implicit-bench-1thread.csv results/implicit-bench-2threads.csv \
  --doc results/IMPLICIT.md --doc README.md
scripts/implicit.py --doc results/IMPLICIT.md
scripts/arrangement_table.py results/bench-1thread.csv results/bench-jittered-1thread.csv results/bench-shuffled-1thread.csv \
  --out results/arrangements.md --readme README.md
peer_args=()
if [ "$peer" = 1 ]; then
  scripts/peer_taichi.sh --threads=1,all --csv=results/peer-taichi.csv 2>&1 | tee results/peer-taichi.log
fi
[ -f results/peer-taichi.csv ] && peer_args=(--peer results/peer-taichi.csv)
scripts/make_table.py results/bench-1thread.csv results/bench-2threads.csv "${peer_args[@]}" --readme README.md
scripts/claims.py --out results/claims.csv --readme README.md
scripts/plot_results.py results/bench-1thread.csv results/bench-2threads.csv "${peer_args[@]}" --outdir results
scripts/make_notes.py
