#!/usr/bin/env bash
# Re-runs the analysis of finished pipeline samples with the current binary, e.g. after the
# analysis gained a metric (the maximum-likelihood decay length), without stepping anything:
#
#   scripts/reanalyze.sh N WORKDIR...
#
# For every WORKDIR/seed*/abrade.h5 it analyses the exact state at N detached particles into
# at_detached_N.h5 and at_detached_N.json beside it (both written atomically, as `analyze`
# always does). The next `ssdem run` of the pipeline sees those outputs as made outside it
# and analyses them again, to the same values. SSDEM overrides the binary
# (default target/release/ssdem).
set -euo pipefail
[ $# -ge 2 ] || { sed -n '2,11p' "$0"; exit 2; }
n=$1; shift
bin=${SSDEM:-$(dirname "$0")/../target/release/ssdem}
failed=0
for w in "$@"; do
  for d in "$w"/seed*/; do
    d=${d%/}
    [ -f "$d/abrade.h5" ] || continue
    # one sample that cannot be analysed (e.g. it never reached N) does not stop the rest
    if ! "$bin" analyze "$d/abrade.h5" -o "$d/at_detached_$n.h5" --json "$d/at_detached_$n.json" --at-detached "$n" --force --quiet; then
      echo "reanalyze: $d failed" >&2
      failed=$((failed + 1))
    elif ! grep -q '"crack_depth_p90"' "$d/at_detached_$n.json"; then
      # the newest summary key: a binary without it is older than this script
      echo "reanalyze: $bin wrote no crack_depth_p90 into $d/at_detached_$n.json: rebuild it" >&2
      exit 1
    fi
  done
done
[ "$failed" -eq 0 ] || { echo "reanalyze: $failed samples failed" >&2; exit 1; }
