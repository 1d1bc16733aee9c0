#!/usr/bin/env bash
# The test command: set up, then format and lint checks and the whole test suite (unit,
# physics, determinism, end to end with the h5py checker).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export SSDEM_PYTHON="$PWD/.venv/bin/python"
cargo fmt --check
cargo clippy --release --all-targets --quiet -- -D warnings
cargo test --release
