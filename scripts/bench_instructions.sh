#!/usr/bin/env bash
# Counts the instructions of ssdem's step loop on a bench scene with callgrind: exact counts,
# which a shared, noisy host does not blur (docs/performance.md, tenth sitting). Prints the
# instructions per sphere and step, and those of the joint kernel per joint, of the rest of
# the force evaluation per sphere and of the kick and drift per sphere.
#
#   scripts/bench_instructions.sh [-s STEPS] [-a "BENCH ARGS"] [BIN]
#
# BIN defaults to target/release/ssdem; one thread; SCENE defaults to
# ../shared/bench/scene8k.txt.gz (override with SSDEM_BENCH_SCENE). Needs valgrind
# (apt-get install valgrind), which lacks AVX-512: the lanes are AVX2.
set -euo pipefail
steps=300 extra=()
while getopts "s:a:" o; do
  case $o in
    s) steps=$OPTARG ;;
    a) read -r -a extra <<<"$OPTARG" ;;
    *) sed -n '2,11p' "$0"; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
bin=${1:-$(dirname "$0")/../target/release/ssdem}
scene=${SSDEM_BENCH_SCENE:-$(dirname "$0")/../../shared/bench/scene8k.txt.gz}
command -v valgrind >/dev/null || { echo "bench_instructions: valgrind not found (apt-get install valgrind)" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
valgrind --tool=callgrind --callgrind-out-file="$out/cg" "$bin" bench --scene "$scene" --threads 1 --steps "$steps" ${extra[@]+"${extra[@]}"} >"$out/bench" 2>"$out/vg" || {
  echo "bench_instructions: the bench failed under valgrind:" >&2
  { cat "$out/bench"; grep -v '^==' "$out/vg"; } | tail -n 5 >&2
  exit 1
}
callgrind_annotate --inclusive=yes "$out/cg" >"$out/ann" 2>/dev/null
# the inclusive count of the first line naming a function
# (empty when none does, for the check below)
count() { { grep -m1 -E "[: ]$1( \[|$)" "$out/ann" || true; } | awk '{gsub(",", "", $1); print $1}'; }
read -r n joints < <(sed -n 's/.*: \([0-9]*\) particles, \([0-9]*\) joints.*/\1 \2/p' "$out/bench") || true
# the joints the engine evaluates: those inside the rigid type-3 layer are skipped
evaluated=$(sed -n 's/^joints evaluated: \([0-9]*\) of .*/\1/p' "$out/bench")
joints=${evaluated:-$joints}
step=$(count 'ssdem::engine::Engine::step')
eval=$(count 'ssdem::engine::Engine::evaluate')
# (forces::joint_pass since the passes have a file each; the older path for older binaries)
jk=$(count 'ssdem::engine::forces::(joint_pass::)?joints_kernel')
kd=$(count 'ssdem::integrate::kick_drift')
# a function the compiler inlined has no line of its own: say so rather than print nonsense
for v in n joints step eval jk kd; do
  [ -n "${!v}" ] || { echo "bench_instructions: no count for $v (inlined, or the bench printed no scene line)" >&2; exit 1; }
done
grep -E "digest" "$out/bench"
# the force evaluation runs once per step and once more before the timed loop (Engine::prime)
awk -v n="$n" -v j="$joints" -v s="$steps" -v step="$step" -v ev="$eval" -v jk="$jk" -v kd="$kd" 'BEGIN {
  ps = n * s
  printf "instructions per sphere and step: %.0f\n", step / ps
  printf "joint kernel, per joint evaluated: %.0f\n", jk / (j * (s + 1))
  printf "contacts, gather and closing half kick, per sphere: %.0f\n", (ev - jk) / (n * (s + 1))
  printf "kick and drift, per sphere: %.0f\n", kd / ps
}'
