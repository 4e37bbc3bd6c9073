#!/usr/bin/env bash
# The whole test suite (the README's test command). Release profile: the numeric code
# (burn, parry, rapier) is far too slow unoptimised, and it shares one dependency build
# with `cargo run --release`. Then the Python package: built with maturin into a virtual
# environment (${REARRANGE_VENV:-$HOME/.cache/rearrange-venv}, made on first use) and tested
# with pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/rearrange-target}"
# The sentence encoder (all-MiniLM-L6-v2) for the SBERT tests; they fail without it here.
scripts/fetch-models.sh
export REARRANGE_REQUIRE_MINILM=1
cargo test --release --locked "$@"
# The Python tests compare the package's plans with this binary's.
cargo build --release --locked --quiet
VENV="${REARRANGE_VENV:-$HOME/.cache/rearrange-venv}"
PY=$(command -v python3 || command -v python)
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet pytest .
"$VENV/bin/python" -m pytest -q python/tests
