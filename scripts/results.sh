#!/usr/bin/env bash
# One recorded run of every measurement behind docs/results.md (issue 8): all `rearrange eval`
# suites and `rearrange bench`, on the shipped models, into one folder, with the machine, the
# commit and the wall time of each step. Usage:
#
#   scripts/results.sh [OUT]        # OUT defaults to runs/results-<UTC date>
#
# About 50 minutes on the 2-core reference machine; run it on an otherwise idle machine, since
# the latency columns are wall-clock. Nothing here trains. Copy OUT to docs/results/recorded/
# to publish it (scripts/results.sh does that itself when PUBLISH=1).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/rearrange-target}"
OUT="${1:-runs/results-$(date -u +%Y%m%dT%H%M)}"
mkdir -p "$OUT"
cargo build --release --locked --quiet
BIN="$CARGO_TARGET_DIR/release/rearrange"
scripts/fetch-models.sh >/dev/null

{
  echo "commit: $(git rev-parse HEAD)$(git diff --quiet || echo ' (with uncommitted changes)')"
  echo "started: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
  echo "machine: $(uname -srm), $(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo)"
  echo "cpu: $(awk -F': ' '/model name/ {print $2; exit}' /proc/cpuinfo)"
  echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
} > "$OUT/machine.txt"

# name | arguments (each suite writes NAME.md / NAME.json / plots into its own folder)
STEPS=(
  "default|--suite default --scenes 200"
  "samplers|--suite samplers --scenes 40"
  "guidance|--suite guidance --scenes 200"
  "baseline|--suite baseline --scenes 200"
  "language|--suite language --scenes 100"
  "agreement|--suite agreement --scenes 60"
  "prior|--suite prior --scenes 200"
)
for step in "${STEPS[@]}"; do
  name="${step%%|*}"
  args="${step#*|}"
  t0=$(date +%s)
  # shellcheck disable=SC2086
  "$BIN" eval $args --no-progress --out "$OUT/$name" > "$OUT/$name.log" 2>&1
  echo "$name: rearrange eval $args --out $OUT/$name ($(( $(date +%s) - t0 )) s)" >> "$OUT/machine.txt"
done
t0=$(date +%s)
"$BIN" bench --json "$OUT/bench.json" --out-md "$OUT/bench.md" > "$OUT/bench.log" 2>&1
echo "bench: rearrange bench --json $OUT/bench.json --out-md $OUT/bench.md ($(( $(date +%s) - t0 )) s)" >> "$OUT/machine.txt"
echo "finished: $(date -u +%Y-%m-%dT%H:%M:%SZ)" >> "$OUT/machine.txt"

# One page with every table, in the order above.
{
  echo "# Recorded run"
  echo
  echo '```'
  cat "$OUT/machine.txt"
  echo '```'
  for step in "${STEPS[@]}"; do
    name="${step%%|*}"
    echo
    echo "## $name"
    echo
    sed "s#($OUT/$name/#($name/#g" "$OUT/$name/$name.md"
  done
  echo
  echo "## bench"
  echo
  cat "$OUT/bench.md"
} > "$OUT/README.md"

if [ "${PUBLISH:-0}" = 1 ]; then
  rm -rf docs/results/recorded
  mkdir -p docs/results/recorded
  cp "$OUT/README.md" "$OUT/machine.txt" "$OUT/bench.json" "$OUT/bench.md" docs/results/recorded/
  for step in "${STEPS[@]}"; do
    name="${step%%|*}"
    mkdir -p "docs/results/recorded/$name"
    cp "$OUT/$name"/*.json "docs/results/recorded/$name/"
    for md in "$OUT/$name"/*.md; do
      sed "s#($OUT/$name/#(#g" "$md" > "docs/results/recorded/$name/$(basename "$md")"
    done
    cp "$OUT/$name"/*.png "docs/results/recorded/$name/" 2>/dev/null || true
  done
fi
echo "$OUT"
