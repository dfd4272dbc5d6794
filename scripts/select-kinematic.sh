#!/usr/bin/env bash
# Chooses the options of the `kinematic` preset on validation data only: a data set of its own
# (`1043-syn --seed 11`, never used for the figures in core/docs/model-card.md), three stratified 7:3
# splits per candidate, one option changed at a time from the preset. Prints one markdown row per
# candidate (mean ± sd over the splits) and keeps every eval summary in $OUT.
# Usage: scripts/select-kinematic.sh [candidate-name ...]   (default: all candidates)
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${SCENERISK_BIN:-}"
if [ -z "$bin" ]; then
  cargo build -q --release -p scenerisk
  bin="${CARGO_TARGET_DIR:-target}/release/scenerisk"
fi
out="${OUT:-selection}"
mkdir -p "$out" data
[ -f data/selection-seed11.jsonl ] || "$bin" simulate --preset 1043-syn --seed 11 --out data/selection-seed11.jsonl --quiet

declare -A candidates=(
  [preset]=""
  [hidden-100]="--hidden 100 --lstm-hidden 100"
  [hidden-32]="--hidden 32 --lstm-hidden 32"
  [layers-1]="--layers 1"
  [layers-3]="--layers 3"
  [sum]="--aggregation sum"
  [lr-3e-4]="--lr 3e-4"
  [dropout-0.3]="--dropout 0.3"
  [no-mirror]="--mirror false"
  [temporal-mean]="--temporal mean"
  [sagpool]="--pooling sagpool"
  [mr-gcn]="--conv mr-gcn"
  [patience-40]="--patience 40"
  [lanes-relative]="--graph-config $out/lanes-relative.toml"
  [no-same-lane]="--graph-config $out/no-same-lane.toml"
  [visible-25]="--graph-config $out/visible-25.toml"
)
# The preset's graphs (`GraphConfig::kinematic`) with one setting changed.
kinematic_toml() { # name, lanes, same_lane_relation, visible
  printf 'lanes = "%s"\nsame_lane_relation = %s\n[thresholds]\nvisible = %s\n[attributes]\n' "$2" "$3" "$4" > "$out/$1.toml"
}
kinematic_toml lanes-relative relative true 50.0
kinematic_toml no-same-lane adjacent false 50.0
kinematic_toml visible-25 adjacent true 25.0
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(preset hidden-100 hidden-32 layers-1 layers-3 sum lr-3e-4 dropout-0.3 no-mirror temporal-mean sagpool mr-gcn patience-40 lanes-relative no-same-lane visible-25)
echo "| candidate | options | accuracy | ROC AUC | best epochs | seconds |"
echo "|---|---|---|---|---|---|"
for name in "${names[@]}"; do
  opts=${candidates[$name]}
  start=$(date +%s)
  # shellcheck disable=SC2086
  "$bin" eval --data data/selection-seed11.jsonl --splits 3 --jobs 2 --preset kinematic $opts \
    --summary "$out/$name.json" > "$out/$name.txt" 2> "$out/$name.err"
  seconds=$(( $(date +%s) - start ))
  python3 - "$out/$name.json" "$name" "$opts" "$seconds" <<'PY'
import json, statistics, sys
summary, name, opts, seconds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
row = [r for r in json.load(open(summary))["rows"] if r["name"] == "model"][0]
def cell(metric):
    values = [s[metric] for s in row["splits"]]
    return f"{statistics.mean(values):.3f}±{statistics.stdev(values):.3f}"
epochs = ", ".join(str(e) for e in row["best_epochs"])
print(f"| {name} | `{opts or '(the preset)'}` | {cell('accuracy')} | {cell('auc')} | {epochs} | {seconds} |")
PY
done
