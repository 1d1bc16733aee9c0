#!/usr/bin/env bash
# The main job: set up, run the quick pipeline (generate → sinter → compact → abrade →
# analyze, with the h5py checker on every file), then draw the figures.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export SSDEM_PYTHON="$PWD/.venv/bin/python"
./target/release/ssdem run pipelines/quick.json "$@"
.venv/bin/python scripts/plot_run.py work/quick
