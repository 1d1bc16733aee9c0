#!/usr/bin/env bash
# The paper study (issue 8): the four abrasive cases of Iordanoff et al. (2008) on five
# independent samples (pipelines/paper.json), then the summaries (data/paper/), Fig. 7-10
# (docs/figures/paper_fig*.png) and the verdicts with the generated report (docs/paper.md).
# About an hour on 2 cores; a second call only redraws (every stage is up to date or
# recorded as failed), and an interrupted call resumes where it stopped.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export SSDEM_PYTHON="$PWD/.venv/bin/python"
# Two of the twenty abrasions stop on a blow-up after their sample is consumed; `run` records
# them (not retried) and exits non-zero. What they reached before is kept by paper_collect.py.
./target/release/ssdem run pipelines/paper.json --jobs 2 "$@" ||
  echo "paper.sh: some stages failed (see above); collecting what the others made" >&2
.venv/bin/python scripts/paper_collect.py work/paper --out data/paper
.venv/bin/python scripts/paper_figures.py work/paper --out docs/figures
.venv/bin/python scripts/paper_verdicts.py data/paper --markdown docs/paper.md --figures docs/figures \
  --discussion docs/paper_discussion.md
