#!/usr/bin/env bash
# Compares ssdem binaries on one bench scene by alternating runs, the way docs/performance.md
# measures: on a shared, noisy machine only runs interleaved in one sitting compare.
#
#   scripts/bench_compare.sh [-r ROUNDS] [-t THREADS] [-s STEPS] [-a "BENCH ARGS"] BIN...
#
# Each round runs every binary once (`BIN bench --scene SCENE --threads T --steps S ARGS`,
# e.g. -a "--order file" or -a "--tile 11");
# prints, per binary, the best and the median particle-steps/s and the state digests seen
# (one digest per binary means no bit moved between its runs; equal digests across binaries
# mean the change kept the bits). SCENE defaults to ../shared/bench/scene8k.txt.gz
# (override with SSDEM_BENCH_SCENE).
set -euo pipefail
rounds=5 threads=1 steps=1000 extra=()
while getopts "r:t:s:a:" o; do
  case $o in
    r) rounds=$OPTARG ;; t) threads=$OPTARG ;; s) steps=$OPTARG ;;
    a) read -r -a extra <<<"$OPTARG" ;;
    *) sed -n '2,13p' "$0"; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
[ $# -gt 0 ] || { sed -n '2,13p' "$0"; exit 2; }
scene=${SSDEM_BENCH_SCENE:-$(dirname "$0")/../../shared/bench/scene8k.txt.gz}
for _ in $(seq "$rounds"); do
  for b in "$@"; do
    out=$("$b" bench --scene "$scene" --threads "$threads" --steps "$steps" ${extra[@]+"${extra[@]}"})
    rate=$(sed -n 's/^particle-steps\/s: //p' <<<"$out")
    digest=$(sed -n 's/^state digest: //p' <<<"$out")
    echo "$b $rate $digest"
  done
done | python3 -c '
import collections, statistics, sys
rates, digests = collections.defaultdict(list), collections.defaultdict(set)
for line in sys.stdin:
    b, rate, digest = line.split()
    rates[b].append(float(rate))
    digests[b].add(digest)
for b, v in rates.items():
    seen = " ".join(sorted(digests[b]))
    print(f"{b}: best {max(v):.3e}  median {statistics.median(v):.3e}  ({len(v)} runs; digest {seen})")
'
