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
if ! command -v arm-none-eabi-gcc >/dev/null 2>&1 || [ ! -d /usr/lib/arm-none-eabi/newlib ]; then
  echo "== installing gcc-arm-none-eabi and libnewlib-arm-none-eabi (the Crazyflie firmware build)"
  apt-get install -y -qq gcc-arm-none-eabi libnewlib-arm-none-eabi >/dev/null 2>&1 || { apt-get update -qq && apt-get install -y -qq gcc-arm-none-eabi libnewlib-arm-none-eabi; }
fi
if ! python3 -c "import cflib, cryptography" >/dev/null 2>&1; then
  echo "== installing cflib and cryptography (host-link's test against Bitcraze's Python client)"
  python3 -m pip install -q cflib cryptography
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
cargo run --quiet --bin dvgc -- compile specs/two_goals.tl
cargo run --quiet --bin dvgc -- inspect out/two_goals.dvgb

echo "== a real Crazyflie firmware: the app built into cf2.bin (vendored crazyflie-firmware), image checked"
# The snapshot of Bitcraze's crazyflie-firmware that the build needs and no
# registry has (docs/firmware.md says what it is).
vendor="${DVG_VENDOR:-$(pwd)/../shared/vendor}"
snapshot="$vendor/crazyflie-firmware-2a18fc29.tar.gz"
cf="target/crazyflie-firmware"
# The marker says the unpack finished; a header from deep in the tree says
# nothing was lost since (a copied or truncated target/ once lacked them).
if [ ! -f "$cf/.dvg-unpacked-2a18fc29" ] || [ ! -f "$cf/src/lib/CMSIS/STM32F4xx/Include/stm32f4xx.h" ] \
  || [ ! -f "$cf/vendor/CMSIS/CMSIS/DSP/Include/arm_math.h" ]; then
  [ -f "$snapshot" ] || { echo "no firmware snapshot at $snapshot (set DVG_VENDOR)"; exit 1; }
  rm -rf "$cf" && mkdir -p target
  tar -xzf "$snapshot" -C target
  # The firmware's version script needs a git repository.
  (cd "$cf" && git init -q && git -c user.name=ci -c user.email=ci@localhost commit -q --allow-empty -m snapshot)
  touch "$cf/.dvg-unpacked-2a18fc29"
fi
cargo run --quiet --bin dvgc -- firmware out/two_goals.dvgb --out target/cf2 --crazyflie-firmware "$cf" --jobs 2 \
  > target/cf2-build.log 2>&1 || { tail -n 60 target/cf2-build.log; exit 1; }
grep -E "^(Flash|RAM|CCM) +\||^(flash|RAM|symbol|app layer|wrote)" target/cf2-build.log
