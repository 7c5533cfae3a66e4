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
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  echo "== installing qemu-system-arm (firmware-in-the-loop tests)"
  apt-get install -y -qq qemu-system-arm >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq qemu-system-arm; }
fi
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
  echo "== installing the thumbv7em-none-eabihf target"
  rustup target add thumbv7em-none-eabihf
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check
(cd firmware/qemu && cargo fmt -- --check)
(cd firmware/crazyflie-app && cargo fmt -- --check)

echo "== cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings
(cd firmware/qemu && cargo clippy --release -- -D warnings)
(cd firmware/crazyflie-app && cargo clippy --release --target thumbv7em-none-eabihf -- -D warnings && cargo clippy --tests -- -D warnings)

echo "== dvg-runtime for the Crazyflie's Cortex-M4F (thumbv7em-none-eabihf, release)"
cargo build -p dvg-runtime --target thumbv7em-none-eabihf --release
size_tool="$(rustc --print sysroot)/lib/rustlib/x86_64-unknown-linux-gnu/bin/llvm-size"
if [ ! -x "$size_tool" ]; then
  rustup component add llvm-tools >/dev/null 2>&1 || true
fi
if [ -x "$size_tool" ]; then
  echo "code and data of the dvg-runtime library (before linking; generic code is sized where the firmware instantiates it):"
  "$size_tool" -t target/thumbv7em-none-eabihf/release/libdvg_runtime.rlib | tail -n 1
fi

echo "== cargo test (includes the firmware-in-the-loop tests under QEMU)"
cargo test --workspace

echo "== Crazyflie app: host tests, thumbv7em build, flash and RAM of its object"
(cd firmware/crazyflie-app && cargo test && cargo build --release --target thumbv7em-none-eabihf)
if [ -x "$size_tool" ]; then
  "$size_tool" firmware/crazyflie-app/target/thumbv7em-none-eabihf/release/libdvgapp.a | grep -E "text|dvgapp-" | sed 's/ (ex .*//'
fi

echo "== README main command"
cargo run --quiet -p dvgc -- compile specs/two_goals.tl
cargo run --quiet -p dvgc -- inspect out/two_goals.dvgb
