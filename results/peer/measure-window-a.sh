#!/usr/bin/env bash
# One window: avx2-mls at 1 and 2 threads, the Taichi peer at 1 and 2 threads, avx2-mls again.
set -euo pipefail
cd /tmp/wt-peer
b=build/release/bench/bench
o=results/peer
load() { echo "load $(cut -d' ' -f1-3 /proc/loadavg) at $(date -u +%H:%M:%S) $1"; }
for round in a b; do
  for t in 1 2; do
    load "before bench avx2-mls --threads=$t ($round)"
    nice -n 0 $b --variant=avx2-mls --threads=$t --benchmark_repetitions=5 --no-peak --benchmark_color=false \
      --csv=$o/avx2-mls-${t}thread-$round.csv > $o/avx2-mls-${t}thread-$round.log 2>&1
    tail -8 $o/avx2-mls-${t}thread-$round.log
  done
  if [ $round = a ]; then
    load "before the peer"
    scripts/peer_taichi.sh --threads=1,2 --csv=results/peer-taichi.csv > $o/peer-taichi.log 2>&1
    grep -v '^\[Taichi\]' $o/peer-taichi.log | grep 'step\|verify\|wrote'
  fi
done
load "end"
