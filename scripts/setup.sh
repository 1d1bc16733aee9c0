#!/usr/bin/env bash
# One-time setup on a fresh Debian machine that has Rust, Python and apt: the HDF5 C library
# (for the hdf5-metno crate), a Python venv with scripts/requirements.txt (h5py, numpy and
# matplotlib for the checker and the plots; scipy, Snakemake, mcap, jsonschema and MDAnalysis
# for the studies and the tests), and the release build of ssdem. Safe to run again: it skips what is there.
set -euo pipefail
cd "$(dirname "$0")/.."

need_apt=()
dpkg -s libhdf5-dev >/dev/null 2>&1 || need_apt+=(libhdf5-dev)
dpkg -s pkg-config >/dev/null 2>&1 || need_apt+=(pkg-config)
# a C compiler and linker: cargo links with cc, and the zstd crate builds C code
command -v cc >/dev/null 2>&1 || need_apt+=(build-essential)
python3 -c "import ensurepip, venv" >/dev/null 2>&1 || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing ${need_apt[*]} (apt)"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null 2>&1 || { echo "setup: not root and no sudo: install ${need_apt[*]} with apt as root, then run this again" >&2; exit 1; }
    SUDO="sudo"
  fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if ! .venv/bin/python -c "import h5py, numpy, scipy, matplotlib, snakemake, snakemake_executor_plugin_slurm, mcap, jsonschema, MDAnalysis" >/dev/null 2>&1; then
  echo "setup: creating .venv with h5py, numpy, scipy, matplotlib, snakemake, mcap, jsonschema, MDAnalysis"
  python3 -m venv .venv
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q -r scripts/requirements.txt
fi

echo "setup: building ssdem (release)"
cargo build --release --quiet
