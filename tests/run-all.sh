#!/usr/bin/env bash
# The whole test suite: formatting, lints, every test of the workspace, and the vcan suite on a
# real vcan0 (tests/vcan/run.sh: the host's if its kernel has vcan, else inside a small VM it
# sets up itself). Run from anywhere; `../shared/` (reference data) must sit beside the checkout.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ ! -d ../shared/benchmark ]; then
  echo "error: ../shared/benchmark (reference data for the tests) is missing beside the checkout" >&2
  exit 1
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets --locked --features fdid-e2e/vcan -- -D warnings
echo "== cargo test"
cargo test --workspace --locked
echo "== vcan suite"
tests/vcan/run.sh
