#!/usr/bin/env bash
# The whole test suite (the README's test command). Release profile: the numeric code
# (burn, parry, rapier) is far too slow unoptimised, and it shares one dependency build
# with `cargo run --release`.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/rearrange-target}"
# The sentence encoder (all-MiniLM-L6-v2) for the SBERT tests; they fail without it here.
scripts/fetch-models.sh
export REARRANGE_REQUIRE_MINILM=1
cargo test --release --locked "$@"
