#!/usr/bin/env bash
# The test command: set up, then format and lint checks and the whole test suite (unit,
# physics, determinism, end to end with the h5py checker).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export SSDEM_PYTHON="$PWD/.venv/bin/python"
# the format and lint checks need rustup's components; a toolchain without rustup skips them
for c in rustfmt clippy; do
  if ! cargo "${c/rustfmt/fmt}" --version >/dev/null 2>&1 && command -v rustup >/dev/null 2>&1; then
    echo "test: installing $c (rustup component add $c)"
    rustup component add "$c" >/dev/null 2>&1 || echo "test: could not install $c"
  fi
done
if cargo fmt --version >/dev/null 2>&1; then cargo fmt --check; else echo "test: rustfmt not installed, format check skipped"; fi
if cargo clippy --version >/dev/null 2>&1; then
  cargo clippy --release --all-targets --quiet -- -D warnings
else
  echo "test: clippy not installed, lint skipped"
fi
cargo test --release
