#!/usr/bin/env bash
# Compares ssdem binaries on one bench scene by alternating runs, the way docs/performance.md
# measures: on a shared, noisy machine only runs interleaved in one sitting compare.
#
#   scripts/bench_compare.sh [-r ROUNDS] [-t THREADS] [-s STEPS] [-a "BENCH ARGS"] BIN[@T]...
#
# Each round runs every binary once (`BIN bench --scene SCENE --threads T --steps S ARGS`,
# e.g. -a "--order file" or -a "--tile 11"); BIN@T runs BIN with T threads instead of
# -t's, so `BIN@1 BIN@2` measures the two-thread speed-up in alternation;
# prints, per binary, the best and the median particle-steps/s and the state digests seen
# (one digest per binary means no bit moved between its runs; equal digests across binaries
# mean the change kept the bits), and for two binaries the median and range of the ratio
# second/first within a round. SCENE defaults to ../shared/bench/scene8k.txt.gz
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
    bin=${b%@*} t=$threads
    [ "$bin" = "$b" ] || t=${b##*@}
    out=$("$bin" bench --scene "$scene" --threads "$t" --steps "$steps" ${extra[@]+"${extra[@]}"})
    rate=$(sed -n 's/^particle-steps\/s: //p' <<<"$out")
    digest=$(sed -n 's/^state digest: //p' <<<"$out")
    # --terms and --scale print lines of their own, which this script does not compare
    [ -n "$rate" ] && [ -n "$digest" ] || { echo "bench_compare: $bin printed no 'particle-steps/s:' or 'state digest:' line (--terms and --scale are not compared here)" >&2; exit 1; }
    echo "$b $rate $digest"
  done
done | python3 -c '
import collections, statistics, sys
rates, digests = collections.defaultdict(list), collections.defaultdict(set)
order = []
for line in sys.stdin:
    b, rate, digest = line.split()
    if b not in order:
        order.append(b)
    rates[b].append(float(rate))
    digests[b].add(digest)
for b, v in rates.items():
    seen = " ".join(sorted(digests[b]))
    print(f"{b}: best {max(v):.3e}  median {statistics.median(v):.3e}  ({len(v)} runs; digest {seen})")
if len(order) == 2:
    r = [y / x for x, y in zip(rates[order[0]], rates[order[1]])]
    print(f"{order[1]} / {order[0]}, within a round: median {statistics.median(r):.3f}  range {min(r):.3f} … {max(r):.3f}")
'
