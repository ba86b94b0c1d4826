#!/usr/bin/env bash
# The project's test command (README, .ci/run): formatting, lints, and every test of the workspace,
# in the release profile so that later steps (the vcan VM tests) reuse the same build.
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo fmt --check"
cargo fmt --all --check

echo "== cargo clippy (deny warnings)"
cargo clippy --workspace --all-targets --release -- -D warnings

echo "== cargo test --workspace --release"
cargo test --workspace --release
