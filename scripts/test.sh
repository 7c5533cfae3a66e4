#!/usr/bin/env bash
# The project's test command: installs what a fresh machine lacks, then
# checks formatting and lints, and runs every test of the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."

need_component() {
  if ! cargo "$1" --version >/dev/null 2>&1; then
    echo "== installing rustup component $2"
    rustup component add "$2"
  fi
}
need_component fmt rustfmt
need_component clippy clippy
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
  echo "== installing the thumbv7em-none-eabihf target"
  rustup target add thumbv7em-none-eabihf
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check

echo "== cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings

echo "== dvg-runtime for the Crazyflie's Cortex-M4F (thumbv7em-none-eabihf, release)"
cargo build -p dvg-runtime --target thumbv7em-none-eabihf --release

echo "== cargo test"
cargo test --workspace

echo "== README main command"
cargo run --quiet -p dvgc -- dvg specs/two_goals.tl
