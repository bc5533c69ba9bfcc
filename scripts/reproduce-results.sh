#!/usr/bin/env bash
# Re-makes the committed results on this machine, in parts, with bench's protocol (samples
# of whole steps until every headline median's 95 % interval is within +-3 %):
#   bench-1thread         every variant but the references and the PolyPIC rungs, steady
#                         setup, 1 thread (the README's table)
#   bench-slow-1thread    the double-precision references and the PolyPIC rungs, 1 thread
#                         (slow at 8M particles: 2-25 s a step)
#   bench-2threads        the threaded variants at 2 threads
#   bench-jittered-1thread, bench-shuffled-1thread
#                         the blocked and dense float SIMD variants on other arrangements
#   claims-1thread, claims-2threads
#                         the paper's falling setup: the baseline, avx2-apic, avx2-mls and
#                         avx2-mls-node4 in one interleaved run per thread count (claims.py)
#   implicit-bench-1thread, implicit-bench-2threads
#                         implicit MLS-MPM's Hessian action and step (--hvp)
#   implicit-study        explicit against backward Euler on a stiff scene (scripts/implicit.py)
#   accuracy              the accuracy knobs (scripts/accuracy.py: results/accuracy.csv)
#   effects               each material and effect (scripts/effects.py: results/effects.csv)
#   svd                   the materials' 3x3 SVD and rotations alone (svd_bench: results/svd.csv)
#   materials-1thread, materials-2threads
#                         each model's step after impact (scripts/materials.py: results/materials-*.csv)
#   peer-taichi           the Taichi peer, only when asked (--peer or MPM_PEER=1): installs
#                         Taichi from PyPI into .venv-peer/
# then the tables, the claims, the plots and results/NOTES.md from whatever parts exist.
#
# Resumable: each part writes its CSV as it finishes, and a part whose CSV exists, comes
# from a clean tree, and names a revision whose code (everything but results/, tests/,
# docs/, .ci/ and Markdown files: what builds and runs the parts) is the code of this one
# is skipped. So a run that does not fit one session
# goes on where it stopped, and committing finished parts does not invalidate them.
# results/parts.csv records how long each part took (part,seconds,revision,finished).
# --only=a,b runs just those parts (and the tables); --redo re-runs parts that exist.
#
# Committed results must come from a quiet machine and a clean tree: every bench run is
# given --require-quiet (it fails, writing nothing, when other processes took more than a
# tenth of a core while it timed), and a tree with uncommitted changes is refused. The
# options --allow-noisy (keep a noisy run's results, marked NOISY in their quiet_note) and
# --allow-dirty (run from a dirty tree; the CSVs' git_revision then ends in -dirty, and
# such parts are never kept by a later run) override.
set -euo pipefail
cd "$(dirname "$0")/.."
peer=${MPM_PEER:-0}
noisy=()
dirty=0
redo=0
only=""
for arg in "$@"; do
  case $arg in
    --peer) peer=1 ;;
    --allow-noisy) noisy=(--allow-noisy) ;;
    --allow-dirty) dirty=1 ;;
    --redo) redo=1 ;;
    --only=*) only=,${arg#--only=}, ;;
    *) echo "reproduce-results.sh: unknown argument '$arg' (valid: --peer, --allow-noisy, --allow-dirty, --redo, --only=PART,...; or MPM_PEER=1 in the environment)" >&2; exit 2 ;;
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
ladder=$($bench --list | awk 'NR > 1 && $4 != "ref" && $2 != "polypic" && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
slow=$($bench --list | awk 'NR > 1 && ($4 == "ref" || $2 == "polypic") && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
common=(--benchmark_color=false --require-quiet "${noisy[@]}")

# fresh CSV: the CSV exists, its git_revision is clean, and that revision's code is this one's.
fresh() {
  [ -f "$1" ] || return 1
  local rev
  rev=$(python3 -c 'import csv,sys; r=next(csv.DictReader(open(sys.argv[1])), {}); print(r.get("git_revision", ""))' "$1" 2>/dev/null) || return 1
  [ -n "$rev" ] && [ "${rev%-dirty}" = "$rev" ] || return 1
  git cat-file -e "$rev^{commit}" 2>/dev/null || return 1
  git diff --quiet "$rev" HEAD -- . ':(exclude)results' ':(exclude)tests' ':(exclude)docs' ':(exclude)*.md' ':(exclude).ci'
}

# part NAME CSV COMMAND...: runs COMMAND (its output to results/NAME.log) unless CSV is fresh.
part() {
  local name=$1 out=$2
  shift 2
  if [ -n "$only" ] && [[ $only != *,$name,* ]]; then return 0; fi
  if [ "$redo" = 0 ] && fresh "$out"; then
    echo "reproduce-results.sh: part $name: $out is from this code already; kept" >&2
    return 0
  fi
  echo "reproduce-results.sh: part $name ..." >&2
  local t0=$SECONDS
  "$@" 2>&1 | tee "results/$name.log"
  local took=$((SECONDS - t0))
  [ -f results/parts.csv ] || echo "part,seconds,revision,finished" > results/parts.csv
  echo "$name,$took,$(git rev-parse --short=12 HEAD),$(date -u +%Y-%m-%dT%H:%M:%SZ)" >> results/parts.csv
  echo "reproduce-results.sh: part $name took $took s" >&2
}

part bench-1thread results/bench-1thread.csv \
  $bench "${common[@]}" --variant="$ladder" --threads=1 --csv=results/bench-1thread.csv --steps-csv=results/bench-1thread-steps.csv
part bench-slow-1thread results/bench-slow-1thread.csv \
  $bench "${common[@]}" --variant="$slow" --threads=1 --csv=results/bench-slow-1thread.csv
part bench-2threads results/bench-2threads.csv \
  $bench "${common[@]}" --variant="$threaded" --threads=2 --csv=results/bench-2threads.csv
for a in jittered shuffled; do
  part bench-$a-1thread results/bench-$a-1thread.csv \
    $bench "${common[@]}" --variant="$arranged" --arrangement=$a --threads=1 --csv=results/bench-$a-1thread.csv
done
# The paper's claims: its falling setup, the four variants of the claims in one interleaved
# run per thread count (the single-threaded baseline measured once in each).
claimed=baseline-apic,avx2-apic,avx2-mls,avx2-mls-node4
part claims-1thread results/claims-1thread.csv \
  $bench "${common[@]}" --setup=falling --variant=$claimed --threads=1 --csv=results/claims-1thread.csv \
  --steps-csv=results/claims-1thread-steps.csv
part claims-2threads results/claims-2threads.csv \
  $bench "${common[@]}" --setup=falling --variant=$claimed --threads=2 --csv=results/claims-2threads.csv
# The peer runs the falling setup too, right after the claims' runs it is compared with.
if [ "$peer" = 1 ]; then
  part peer-taichi results/peer-taichi.csv scripts/peer_taichi.sh --threads=1,all --csv=results/peer-taichi.csv
fi
# Implicit MLS-MPM (results/IMPLICIT.md): the Hessian action and the backward-Euler step of
# the variants with implicit ops at 1 thread, the threaded one at 2.
part implicit-bench-1thread results/implicit-bench-1thread.csv \
  $bench "${common[@]}" --variant=avx2-mls,ref-mls --hvp --implicit-steps=3 --threads=1 --csv=results/implicit-bench-1thread.csv
part implicit-bench-2threads results/implicit-bench-2threads.csv \
  $bench "${common[@]}" --variant=avx2-mls --hvp --implicit-steps=3 --threads=2 --csv=results/implicit-bench-2threads.csv
part implicit-study results/implicit.csv scripts/implicit.py --doc results/IMPLICIT.md
part accuracy results/accuracy.csv scripts/accuracy.py --out=results/accuracy.csv
part effects results/effects.csv scripts/effects.py --readme=README.md
# The materials' 3x3 kernels alone, and what each model costs after impact (results/MATERIALS.md).
part svd results/svd.csv build/release/bench/svd_bench --csv=results/svd.csv
part materials-1thread results/materials-1thread.csv scripts/materials.py --variants=avx2-mls,avx2-mls-dense \
  --threads=1 --out=results/materials-1thread.csv --doc=results/materials-1thread.md --bench-args="${common[*]}"
part materials-2threads results/materials-2threads.csv scripts/materials.py --variants=avx2-mls \
  --threads=2 --out=results/materials-2threads.csv --doc=results/materials-2threads.md --bench-args="${common[*]}"

# Tables, claims, plots and notes from the parts that exist.
[ -f results/implicit-bench-1thread.csv ] && [ -f results/implicit-bench-2threads.csv ] &&
  scripts/implicit_bench_table.py results/implicit-bench-1thread.csv results/implicit-bench-2threads.csv \
    --doc results/IMPLICIT.md --doc README.md
[ -f results/bench-jittered-1thread.csv ] && [ -f results/bench-shuffled-1thread.csv ] &&
  scripts/arrangement_table.py results/bench-1thread.csv results/bench-jittered-1thread.csv results/bench-shuffled-1thread.csv \
    --out results/arrangements.md --readme README.md
peer_args=()
[ -f results/peer-taichi.csv ] && peer_args=(--peer results/peer-taichi.csv)
against=()
[ -f results/peer-taichi.csv ] && [ -f results/claims-1thread.csv ] && [ -f results/claims-2threads.csv ] &&
  against=(--peer-against results/claims-1thread.csv --peer-against results/claims-2threads.csv)
scripts/make_table.py results/bench-1thread.csv results/bench-2threads.csv "${peer_args[@]}" "${against[@]}" --readme README.md
[ -f results/claims-1thread.csv ] && [ -f results/claims-2threads.csv ] &&
  scripts/claims.py --from-csv results/claims-1thread.csv results/claims-2threads.csv --out results/claims.csv --readme README.md
scripts/plot_results.py results/bench-1thread.csv results/bench-2threads.csv "${peer_args[@]}" --outdir results
scripts/make_notes.py
