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
#   svd-step              the same one step after an SVD, where the warm start has its guess
#                         (svd_bench --input=step: results/svd-step.csv)
#   materials-1thread, materials-2threads
#                         each model's step after impact (scripts/materials.py: results/materials-*.csv)
#   peer-taichi           the Taichi peer, only when asked (--peer or MPM_PEER=1): installs
#                         Taichi from PyPI into .venv-peer/
# then the tables, the claims, the plots (the accuracy table and plots too) and
# results/NOTES.md from whatever parts exist.
#
# Resumable: each part writes its CSV as it finishes. A part is kept (not re-run) when
#   - its CSV exists and comes from a clean tree (its git_revision has no -dirty), and
#   - nothing the part depends on changed between that revision and HEAD: the build (the
#     C++ sources, the CMake files and install-deps.sh: $build_deps below) and the scripts
#     and scenes the part runs (its own list), and
#   - its command is the one that made it (results/parts.csv keeps a hash of each part's
#     command; rows from before that column are taken as matching).
# So a run that does not fit one session goes on where it stopped; committing finished
# parts, tests, docs or a script another part runs does not invalidate a part.
# results/parts.csv records each part's run (part,seconds,revision,finished,command_sha,cpu).
# The processor changes between sessions, so the parts of one regeneration may come from
# different machines: each CSV names its own (cpu), and the tables say which part ran where.
# --only=a,b runs just those parts (and the tables); --redo re-runs parts that exist;
# --status lists every part as kept, stale (and why) or missing, and exits, building nothing.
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
status=0
for arg in "$@"; do
  case $arg in
    --peer) peer=1 ;;
    --allow-noisy) noisy=(--allow-noisy) ;;
    --allow-dirty) dirty=1 ;;
    --redo) redo=1 ;;
    --status) status=1 ;;
    --only=*) only=,${arg#--only=}, ;;
    *) echo "reproduce-results.sh: unknown argument '$arg' (valid: --peer, --allow-noisy, --allow-dirty, --redo, --status, --only=PART,...; or MPM_PEER=1 in the environment)" >&2; exit 2 ;;
  esac
done
if [ "$status" = 0 ] && [ "$dirty" = 0 ] && [ -n "$(git status --porcelain --untracked-files=no 2>/dev/null)" ]; then
  echo "reproduce-results.sh: the tree has uncommitted changes (git status); commit them first, so that the results name the code they came from, or pass --allow-dirty" >&2
  exit 2
fi
bench=build/release/bench/bench
if [ "$status" = 0 ]; then
  scripts/install-deps.sh >&2
  cmake --preset release >/dev/null
  cmake --build --preset release >&2
elif [ ! -x $bench ]; then
  echo "reproduce-results.sh: --status needs $bench for the variant lists; build it first (cmake --preset release && cmake --build --preset release)" >&2
  exit 2
fi
threaded=$($bench --list | awk 'NR > 1 && $8 == "tbb" && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
# The blocked and dense float SIMD variants of quadratic B-splines, for the arrangements
# (the scalar, auto-vectorized and baseline rungs are left out for time: their lattice rows
# are in bench-1thread.csv).
arranged=$($bench --list | awk 'NR > 1 && $3 == 2 && ($4 == "avx2" || $4 == "avx512") && ($5 == "blocked" || $5 == "dense") && $6 == "f32" && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
ladder=$($bench --list | awk 'NR > 1 && $4 != "ref" && $2 != "polypic" && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
slow=$($bench --list | awk 'NR > 1 && ($4 == "ref" || $2 == "polypic") && $9 == "yes" {printf "%s%s", sep, $1; sep = ","}')
common=(--benchmark_color=false --require-quiet "${noisy[@]}")

# The processor, as bench's CSVs name it (their cpu column: /proc/cpuinfo's model name).
this_cpu=$(awk -F': *' '/^model name/ {print $2; exit}' /proc/cpuinfo 2>/dev/null || true)

# What every part depends on: the binaries it runs, so everything that builds them.
build_deps=(CMakeLists.txt CMakePresets.json kernels variants bench scripts/cmake scripts/install-deps.sh)

# csv_field CSV FIELD: FIELD of CSV's first row (nothing when the file or the column is missing).
csv_field() {
  python3 -c 'import csv,sys; r=next(csv.DictReader(open(sys.argv[1])), {}); print(r.get(sys.argv[2], ""))' "$1" "$2" 2>/dev/null || true
}

# why_stale CSV NAME SHA DEPS...: prints why the part is not fresh (nothing when it is).
why_stale() {
  local csv=$1 name=$2 sha=$3
  shift 3
  [ -f "$csv" ] || { echo "no $csv"; return; }
  local rev
  rev=$(csv_field "$csv" git_revision)
  [ -n "$rev" ] || { echo "$csv names no git_revision"; return; }
  [ "${rev%-dirty}" = "$rev" ] || { echo "$csv comes from a dirty tree ($rev)"; return; }
  git cat-file -e "$rev^{commit}" 2>/dev/null || { echo "$csv names revision $rev, which this clone does not have"; return; }
  local changed
  changed=$(git diff --name-only "$rev" HEAD -- "${build_deps[@]}" "$@" | head -3 | tr '\n' ' ')
  [ -z "$changed" ] || { echo "changed since $rev: ${changed% }"; return; }
  local was
  was=$(awk -F, -v p="$name" '$1 == p {s = $5} END {print s}' results/parts.csv 2>/dev/null)
  if [ -n "$was" ] && [ "$was" != "$sha" ]; then
    # The variant lists come from bench --list's 'available', so on another processor (one
    # without AVX-512, say) the same code gives another command: say so.
    local made
    made=$(csv_field "$csv" cpu)
    if [ -n "$made" ] && [ "$made" != "$this_cpu" ]; then
      echo "its command changed (parts.csv: $was, now $sha): measured on $made, and this machine ($this_cpu) runs another variant list"
    else
      echo "its command changed (parts.csv: $was, now $sha)"
    fi
  fi
}

# part NAME CSV "DEPS" COMMAND...: runs COMMAND (its output to results/NAME.log) unless CSV
# is fresh: DEPS are the scripts and scenes, beyond the build, that the part runs.
part() {
  local name=$1 out=$2 deps=$3
  shift 3
  if [ -n "$only" ] && [[ $only != *,$name,* ]]; then return 0; fi
  local sha why
  sha=$(printf '%s\n' "$*" | sha1sum | cut -c1-12)
  # shellcheck disable=SC2086  # deps is a list of paths without spaces
  why=$(why_stale "$out" "$name" "$sha" $deps)
  if [ "$status" = 1 ]; then
    local on=""
    [ -f "$out" ] && on=$(csv_field "$out" cpu)
    printf '%-24s %s\n' "$name" "${why:-kept (from this code already${on:+; measured on $on})}"
    return 0
  fi
  if [ "$redo" = 0 ] && [ -z "$why" ]; then
    echo "reproduce-results.sh: part $name: $out is from this code already; kept" >&2
    return 0
  fi
  echo "reproduce-results.sh: part $name (${why:-redo}) ..." >&2
  local t0=$SECONDS
  "$@" 2>&1 | tee "results/$name.log"
  local took=$((SECONDS - t0))
  [ -f results/parts.csv ] || echo "part,seconds,revision,finished,command_sha,cpu" > results/parts.csv
  echo "$name,$took,$(git rev-parse --short=12 HEAD),$(date -u +%Y-%m-%dT%H:%M:%SZ),$sha,${this_cpu//,/ }" >> results/parts.csv
  echo "reproduce-results.sh: part $name took $took s" >&2
}

part bench-1thread results/bench-1thread.csv "" \
  $bench "${common[@]}" --variant="$ladder" --threads=1 --csv=results/bench-1thread.csv --steps-csv=results/bench-1thread-steps.csv
part bench-slow-1thread results/bench-slow-1thread.csv "" \
  $bench "${common[@]}" --variant="$slow" --threads=1 --csv=results/bench-slow-1thread.csv
part bench-2threads results/bench-2threads.csv "" \
  $bench "${common[@]}" --variant="$threaded" --threads=2 --csv=results/bench-2threads.csv
for a in jittered shuffled; do
  part bench-$a-1thread results/bench-$a-1thread.csv "" \
    $bench "${common[@]}" --variant="$arranged" --arrangement=$a --threads=1 --csv=results/bench-$a-1thread.csv
done
# The paper's claims: its falling setup, the four variants of the claims in one interleaved
# run per thread count (the single-threaded baseline measured once in each). A falling
# sample is a whole 10-step cycle (25 s for baseline-apic at 8M particles), so each variant
# gets 400 s of samples instead of bench's default 120 (which stops the baseline at 6
# samples, an interval of +-6-7 %).
claimed=baseline-apic,avx2-apic,avx2-mls,avx2-mls-node4
part claims-1thread results/claims-1thread.csv "" \
  $bench "${common[@]}" --setup=falling --variant=$claimed --threads=1 --max-seconds=400 \
  --csv=results/claims-1thread.csv --steps-csv=results/claims-1thread-steps.csv
part claims-2threads results/claims-2threads.csv "" \
  $bench "${common[@]}" --setup=falling --variant=$claimed --threads=2 --max-seconds=400 \
  --csv=results/claims-2threads.csv
# The peer runs the falling setup too, right after the claims' runs it is compared with.
if [ "$peer" = 1 ]; then
  part peer-taichi results/peer-taichi.csv "scripts/peer_taichi.sh scripts/peer_taichi.py" \
    scripts/peer_taichi.sh --threads=1,all --csv=results/peer-taichi.csv
fi
# Implicit MLS-MPM (results/IMPLICIT.md): the Hessian action and the backward-Euler step of
# the variants with implicit ops at 1 thread, the threaded one at 2.
part implicit-bench-1thread results/implicit-bench-1thread.csv "" \
  $bench "${common[@]}" --variant=avx2-mls,ref-mls --hvp --implicit-steps=3 --threads=1 --csv=results/implicit-bench-1thread.csv
part implicit-bench-2threads results/implicit-bench-2threads.csv "" \
  $bench "${common[@]}" --variant=avx2-mls --hvp --implicit-steps=3 --threads=2 --csv=results/implicit-bench-2threads.csv
part implicit-study results/implicit.csv "scripts/implicit.py scripts/bench_csv.py scenes" \
  scripts/implicit.py --doc results/IMPLICIT.md
part accuracy results/accuracy.csv "scripts/accuracy.py scenes" \
  scripts/accuracy.py --out=results/accuracy.csv
part effects results/effects.csv "scripts/effects.py scripts/bench_csv.py scenes" \
  scripts/effects.py --readme=README.md
# The materials' 3x3 kernels alone, and what each model costs after impact (results/MATERIALS.md).
part svd results/svd.csv "" build/release/bench/svd_bench --csv=results/svd.csv
part svd-step results/svd-step.csv "" build/release/bench/svd_bench --input=step --csv=results/svd-step.csv
# With --peer the Taichi peer runs every model too, in the same rounds.
materials_peer=()
[ "$peer" = 1 ] && materials_peer=(--peer)
part materials-1thread results/materials-1thread.csv "scripts/materials.py scripts/peer_taichi.sh scripts/peer_taichi.py" \
  scripts/materials.py --variants=avx2-mls,avx2-mls-fused,avx2-mls-dense "${materials_peer[@]}" \
  --threads=1 --out=results/materials-1thread.csv --doc=results/materials-1thread.md --bench-args="${common[*]}"
part materials-2threads results/materials-2threads.csv "scripts/materials.py scripts/peer_taichi.sh scripts/peer_taichi.py" \
  scripts/materials.py --variants=avx2-mls,avx2-mls-fused "${materials_peer[@]}" \
  --threads=2 --out=results/materials-2threads.csv --doc=results/materials-2threads.md --bench-args="${common[*]}"
[ "$status" = 0 ] || exit 0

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
# The accuracy table and plots (README, "What accuracy costs"), from whatever accuracy.csv exists.
[ -f results/accuracy.csv ] && scripts/accuracy_table.py results/accuracy.csv --readme README.md >/dev/null &&
  scripts/plot_accuracy.py results/accuracy.csv --outdir results
# Which floor binds each phase (results/ROOFLINE.md), once bench-1thread.csv has the floors.
head -1 results/bench-1thread.csv | grep -q bytes_per_particle &&
  scripts/floor_table.py results/bench-1thread.csv --doc results/ROOFLINE.md >/dev/null
scripts/make_notes.py
