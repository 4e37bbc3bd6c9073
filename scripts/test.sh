#!/usr/bin/env bash
# The whole test suite (the README's test command). Release profile: the numeric code
# (burn, parry, rapier) is far too slow unoptimised, and it shares one dependency build
# with `cargo run --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/rearrange-target}"
cargo test --release --locked "$@"
