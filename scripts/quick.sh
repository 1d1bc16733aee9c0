#!/usr/bin/env bash
# The main job: set up, run the quick pipeline (generate → sinter → compact → abrade →
# analyze, with the h5py checker on every file), then draw the figures.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export SSDEM_PYTHON="$PWD/.venv/bin/python"
./target/release/ssdem run pipelines/quick.json "$@"
# the figures of the work directory the run used (--workdir, if given)
workdir=work/quick
args=("$@")
for ((k = 0; k < ${#args[@]}; k++)); do
  case "${args[k]}" in
    --workdir) workdir="${args[k + 1]:-$workdir}" ;;
    --workdir=*) workdir="${args[k]#--workdir=}" ;;
  esac
done
.venv/bin/python scripts/plot_run.py "$workdir"
