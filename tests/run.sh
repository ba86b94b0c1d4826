#!/usr/bin/env bash
# The project's test command (README, .ci/run): formatting, lints, every test of the workspace in
# the release profile, the offline checks of the systemd units, then the end-to-end tests on vcan0
# in a qemu VM, which reuse the release binaries built by the tests.
#
#   bash tests/run.sh            everything
#   SKIP_VCAN=1 bash tests/run.sh   without the VM (e.g. on a laptop without qemu)
#   SKIP_FACE=1 bash tests/run.sh   without the face test (network namespaces, Chromium; needs root)
set -euo pipefail
cd "$(dirname "$0")/.."
t0=$(date +%s)
step() { echo; echo "== $1 ($(( $(date +%s) - t0 )) s)"; }

step "cargo fmt --check"
cargo fmt --all --check

step "cargo clippy (deny warnings)"
cargo clippy --workspace --all-targets --release -- -D warnings

step "cargo test --workspace --release"
cargo test --workspace --release

step "systemd units: systemd-analyze verify and security (offline)"
bash systemd/check.sh

if [ "${SKIP_VCAN:-0}" = "1" ]; then
    step "vcan VM tests skipped (SKIP_VCAN=1)"
else
    step "vcan end-to-end tests in qemu"
    cargo build --release --workspace --bins
    bash tests/vcan/run.sh --no-build
fi
if [ "${SKIP_FACE:-0}" = "1" ]; then
    step "face end-to-end test skipped (SKIP_FACE=1)"
else
    step "face end-to-end test: network namespaces, bridges, surface page in headless Chromium"
    cargo build --release -p shieldposed -p shieldpose-tools
    bash tests/face/run.sh --no-build
fi
step "all tests passed"
