#!/usr/bin/env bash
# Fixed cases whose output must not change under a restructuring: plan JSON (timing removed)
# for the README command and seven other cases, `rearrange sample`, `rearrange parse`, and the
# default evaluation on 50 scenes (timings removed).
#   scripts/behaviour-check.sh record   # writes tests/golden/*.json from the current build
#   scripts/behaviour-check.sh check    # reruns every case and diffs against tests/golden/
# Needs the shipped weights and, for the sbert case, the sentence encoder (scripts/fetch-models.sh).
# Float output is only reproducible on one machine kind: record and check on the same machine.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-check}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/rearrange-target}"
# BIN=path runs another build's binary (e.g. one saved before the change).
if [ -z "${BIN:-}" ]; then cargo build --release --locked --quiet; fi
bin="${BIN:-$CARGO_TARGET_DIR/release/rearrange}"
golden=tests/golden
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# Removes every wall-clock field (they differ run to run).
strip() { jq -S 'walk(if type == "object" then with_entries(select(.key | test("^(timing_ms|latency_.*|seconds|peak_rss_mib|wall_s|elapsed_s|ms_per_step)$") | not)) else . end)'; }

plan_case() { # name, then rearrange arguments; exit status 0 or 3 are both results
  local name=$1; shift
  local rc=0
  "$bin" "$@" --json > "$out/$name.raw" 2> "$out/$name.err" || rc=$?
  { strip < "$out/$name.raw"; echo "exit $rc"; } > "$out/$name.json"
}

plan_case readme --scene scenes/shelf.ply --goal "mustard left of can"
plan_case kitchen --scene scenes/kitchen.ply --goal "put the banana on the top shelf and the mug right of the bowl"
plan_case five-seed7 --scene scenes/five_objects.ply --goal "mug in front of cracker box" --seed 7
plan_case top3 --scene scenes/shelf.ply --goal "apple on the bottom shelf" --top 3
plan_case infeasible --scene scenes/three_objects.ply --goal "foam brick on top of master chef can and wood block on top of foam brick" --retries 0
plan_case no-settle --scene scenes/three_objects.ply --goal "wood block between master chef can and foam brick" --no-settle --samples 16
plan_case move --scene scenes/shelf.ply --goal "apple next to mustard" --move apple
if [ -s models/minilm/model.safetensors ] || [ -s "${XDG_CACHE_HOME:-$HOME/.cache}/rearrange/minilm/model.safetensors" ]; then
  plan_case sbert --scene scenes/shelf.ply --goal "mustard left of can" --guidance sbert
fi
"$bin" sample --scene scenes/shelf.ply --samples 8 | strip > "$out/sample.json"
"$bin" parse --scene scenes/kitchen.ply --goal "all the fruit on the top shelf and the mug left of the bowl" | strip > "$out/parse.json"
"$bin" eval --suite default --scenes 50 --out "$out/eval" > "$out/eval.log" 2>&1
for f in "$out"/eval/*.json; do strip < "$f" > "$out/eval-$(basename "$f")"; done

case $mode in
  record)
    rm -f "$golden"/*.json
    cp "$out"/*.json "$golden"/
    echo "recorded $(ls "$golden" | wc -l) cases in $golden";;
  check)
    fail=0
    for g in "$golden"/*.json; do
      n=$(basename "$g")
      if ! diff -q "$g" "$out/$n" > /dev/null 2>&1; then echo "CHANGED: $n"; diff "$g" "$out/$n" | head -20; fail=1; fi
    done
    [ $fail = 0 ] && echo "behaviour unchanged: $(ls "$golden" | wc -l) cases identical"
    exit $fail;;
  *) echo "usage: $0 record|check" >&2; exit 2;;
esac
