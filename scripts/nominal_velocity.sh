#!/usr/bin/env bash
# Issue 4, item 4: LayerOfLittle at the paper's nominal V̄ = 3e-4 (1 m/s) against its 1e-2,
# from the compacted samples of the paper study (run scripts/paper.sh first): each seed is
# abraded at V̄ = 3e-4 until N_d = 150 and then to abrasion time 1e4, and analysed at
# N_d = 150; prints the wall time of each run and a table against the V̄ = 1e-2 runs, and
# draws docs/figures/nominal_velocity.png (seed 1, both velocities, at N_d = 150).
set -euo pipefail
cd "$(dirname "$0")/.."
B=./target/release/ssdem
P=.venv/bin/python
out=work/nominal
mkdir -p "$out"
for k in 1 2 3 4 5; do
  c=work/paper/seed$k/LayerOfLittle/compact.h5
  [ -f "$c" ] || { echo "nominal_velocity: $c missing (run scripts/paper.sh first)" >&2; exit 1; }
  d=$out/seed$k; mkdir -p "$d"
  start=$(date +%s.%N)
  $B abrade "$c" -o "$d/to150.h5" --set abrade.velocity=3e-4 --until-detached 150 --steps 2000000 --quiet --force
  mid=$(date +%s.%N)
  $B abrade "$d/to150.h5" -o "$d/to1e4.h5" --until-time 10000 --quiet --force
  end=$(date +%s.%N)
  $B analyze "$d/to1e4.h5" -o "$d/at150.h5" --json "$d/at150.json" --at-detached 150 --force
  echo "seed $k: wall $(echo "$mid - $start" | bc) s to N_d = 150, $(echo "$end - $start" | bc) s to t = 1e4" | tee "$d/wall.txt"
done
$P - <<'PY'
import json
def stats(xs):
    import math
    m = sum(xs) / len(xs)
    se = (sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) ** 0.5 / math.sqrt(len(xs)) if len(xs) > 1 else float("nan")
    return f"{m:.3g} ± {se:.2g}"
rows = {"3e-4": [json.load(open(f"work/nominal/seed{k}/at150.json")) for k in range(1, 6)],
        "1e-2": [json.load(open(f"data/paper/LayerOfLittle/seed{k}.json"))["at_detached"] for k in range(1, 6)]}
print("| V̄ | abrasion time to N_d = 150 | tool travel | N_bj | cracks | SSD thickness | decay length (R²) |")
print("|---|---|---|---|---|---|---|")
for v, rs in rows.items():
    lam = [r["decay_length"] for r in rs if r["decay_length"] is not None]
    r2 = [r["decay_fit_r2"] for r in rs if r["decay_fit_r2"] is not None]
    print(f"| {v} | {stats([r['abrasion_time'] for r in rs])} | {stats([r['tool_travel'] for r in rs])} | "
          f"{stats([r['n_broken'] for r in rs])} | {stats([r['n_cracks'] for r in rs])} | "
          f"{stats([r['ssd_thickness'] for r in rs])} | {stats(lam)} ({stats(r2)}) |")
PY
$P scripts/compare_profiles.py work/nominal/seed1/at150.h5 work/paper/seed1/LayerOfLittle/at_detached_150.h5 \
  --label "V̄ = 3e-4 (nominal)" --label "V̄ = 1e-2 (paper)" --title "LayerOfLittle seed 1 at N_d = 150" \
  -o docs/figures/nominal_velocity.png
