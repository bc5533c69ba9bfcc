#!/usr/bin/env bash
# Re-makes the committed results on this machine: every variant on the paper's setup
# (8,000,000 particles, lattice) at one thread, the threaded ones at two threads, the
# main ones on jittered particles, and the README's table from those CSVs.
# Then the paper's claims (claims.py), the plots and results/NOTES.md. Takes about 30 minutes on 2 cores;
# run it on an otherwise idle machine.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh >&2
cmake --preset release >/dev/null
cmake --build --preset release >&2
bench=build/release/bench/bench
threaded=$($bench --list | awk 'NR > 1 && $7 == "tbb" && $8 == "yes" {printf "%s%s", sep, $1; sep = ","}')
$bench --benchmark_color=false --variant=all --threads=1 --csv=results/bench-1thread.csv 2>&1 | tee results/bench-1thread.log
$bench --benchmark_color=false --variant="$threaded" --threads=2 --csv=results/bench-2threads.csv 2>&1 | tee results/bench-2threads.log
$bench --benchmark_color=false --variant=baseline-apic,avx2-apic,avx2-mls,avx512-apic,avx512-mls --arrangement=jittered --threads=1 \
  --csv=results/bench-jittered-1thread.csv 2>&1 | tee results/bench-jittered-1thread.log
scripts/make_table.py results/bench-1thread.csv results/bench-2threads.csv --readme README.md
scripts/claims.py --out results/claims.csv --readme README.md
scripts/plot_results.py results/bench-1thread.csv results/bench-2threads.csv --outdir results
scripts/make_notes.py
