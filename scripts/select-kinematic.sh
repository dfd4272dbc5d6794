#!/usr/bin/env bash
# Chooses the options of the `kinematic` preset on validation data only: a data set of its own
# (`1043-syn --seed 11`, never used for the figures in docs/model-card.md), three stratified
# 7:3 splits per candidate. Rounds 1-2: every candidate changes one thing from the starting point
# (`start`: 64 units, no clip summary, graphs with `same_lane_relation = true`), then the best
# graph change is tried with the best model change (`no-same-lane-hidden-100`). Rounds 3-4, from
# round 2's winner: the hybrid readout (`--clip-summary`), one change each, and an ensemble. Round 5:
# the hybrid's summary hidden in half the training steps; round 6: soft labels; round 7: the
# hybrids again once the clip summary held the inverse times; round 8: one change each to it;
# round 9: the validation split, learning rate and patience; round 11: the average of
# independently trained members (the winner, three of them); round 12: soft labels on it;
# round 13: a shown summary at its inference scale; round 14: gradient-boosted trees on the clip
# summary beside the network. The
# rule: the highest mean validation AUC among candidates whose top-α removal lowers the risk more
# than a random vehicle's on at least 80 % of risky validation clips (`--faithfulness`; with a
# margin: round 3's winner had 80.7 % here and 72.2 % on the test splits); a cheaper candidate
# within 0.001 of the best wins the tie.
# Prints one markdown row per candidate (mean ± sd over the splits) and keeps every eval summary
# in $OUT.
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

# Graphs with attributes (so the `kinematic` model and training defaults): name, lanes,
# same_lane_relation, field of view (m).
graphs() {
  printf 'lanes = "%s"\nsame_lane_relation = %s\n[thresholds]\nvisible = %s\n[attributes]\n' "$2" "$3" "$4" > "$out/$1.toml"
}
graphs start adjacent true 50.0
graphs lanes-relative relative true 50.0
graphs no-same-lane adjacent false 50.0
graphs visible-25 adjacent true 25.0

# name → graphs, then model and training options. Every row spells out what differs from the
# preset now, so it reruns as it ran: rounds 1 and 2 ran before the hybrid readout, on the preset
# of then (64 units, no clip summary); rows of rounds 3-5 ran with the 59-value clip summary of
# commit 64fd94b (rerun them there for their figures), round 7 with today's 79 values.
# Rows before round 11 trained one model (`--independent-members 1`, `$single`); rows before
# round 14 had no summary trees (`--summary-trees 0`, `$notrees`). The rows of `--members` and
# `--rescale-shown-summary`, options removed after commit a8cecdc, run only on a build of that
# commit, so the default run leaves them out (`removed`).
notrees="--summary-trees 0"
single="--independent-members 1 $notrees"
then="--hidden 64 --lstm-hidden 64 --clip-summary false --summary-dropout 0 $single"
alone="--summary-dropout 0 $single"
declare -A candidates=(
  [start]="start $then"
  [hidden-100]="start --hidden 100 --lstm-hidden 100 --clip-summary false $alone"
  [hidden-32]="start --hidden 32 --lstm-hidden 32 --clip-summary false $alone"
  [layers-1]="start --layers 1 $then"
  [layers-3]="start --layers 3 $then"
  [sum]="start --aggregation sum $then"
  [lr-3e-4]="start --lr 3e-4 $then"
  [no-mirror]="start --mirror false $then"
  [sagpool]="start --pooling sagpool $then"
  [mr-gcn]="start --conv mr-gcn $then"
  [lanes-relative]="lanes-relative $then"
  [no-same-lane]="no-same-lane $then"
  [visible-25]="visible-25 $then"
  [no-same-lane-hidden-100]="no-same-lane --hidden 100 --lstm-hidden 100 --clip-summary false $alone"
  # Round 3, from round 2's winner (`no-same-lane`): the hybrid readout, then one change each.
  [summary]="no-same-lane --hidden 64 --lstm-hidden 64 --clip-summary $alone"
  [summary-dropout-0.3]="no-same-lane --hidden 64 --lstm-hidden 64 --clip-summary --dropout 0.3 $alone"
  [summary-hidden-32]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary $alone"
  [summary-patience-40]="no-same-lane --hidden 64 --lstm-hidden 64 --clip-summary --patience 40 $alone"
  [summary-wd-5e-3]="no-same-lane --hidden 64 --lstm-hidden 64 --clip-summary --weight-decay 5e-3 $alone"
  [summary-lr-5e-4]="no-same-lane --hidden 64 --lstm-hidden 64 --clip-summary --lr 5e-4 $alone"
  # Round 4: an ensemble of three of the cheaper 32-unit hybrids in one file.
  [summary-hidden-32-members-3]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --members 3 $alone"
  # Round 5 (after round 3's winner failed faithfulness on the test splits): its summary hidden
  # from the classifier in half the training steps.
  [summary-hidden-32-sdrop-0.5]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 $single"
  # Round 6: training towards the raters' mean rating instead of the 0/1 label (`--soft-labels`).
  [soft-labels]="no-same-lane $then --soft-labels"
  # Round 7, after the clip summary gained the inverse times (79 values; rounds 3-5 ran with 59):
  # rounds 3 and 5's hybrids again.
  [inverse-summary-hidden-32]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary $alone"
  [inverse-summary-hidden-32-sdrop-0.5]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 $single"
  [inverse-summary-sdrop-0.5]="no-same-lane --hidden 64 --lstm-hidden 64 --clip-summary --summary-dropout 0.5 $single"
  # Round 8, one change each from round 7's winner: every clip's loss weighed the same, soft
  # labels, three members.
  [unbalanced]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --balance-classes false $single"
  [preset-soft-labels]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --soft-labels $single"
  [preset-members-3]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --members 3 $single"
  # Round 9, one change each from round 7's winner: a smaller or larger validation split, half
  # the learning rate, twice the patience.
  [val-frac-0.1]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --val-frac 0.1 $single"
  [val-frac-0.25]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --val-frac 0.25 $single"
  [preset-lr-5e-4]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --lr 5e-4 $single"
  [preset-patience-40]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --patience 40 $single"
  # Round 10 (Platt scaling on the validation split) ran with a prototype that is not in the
  # repository; its rows are in docs/model-card.md.
  # Round 11: the average of three (or five) presets trained one after the other, each on a
  # validation split of its own.
  [preset-independent-3]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --independent-members 3 $notrees"
  [preset-independent-2]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --independent-members 2 $notrees"
  [preset-independent-5]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --independent-members 5 $notrees"
  # Round 12: round 11's winner with soft labels.
  [preset-independent-3-soft-labels]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --independent-members 3 --soft-labels $notrees"
  # Round 13: a shown summary at the scale inference shows it, not doubled as inverted dropout
  # does (at summary dropout 0.5, and at 0.3).
  [preset-unscaled-summary]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --independent-members 3 --rescale-shown-summary false $notrees"
  [preset-unscaled-summary-0.3]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.3 --independent-members 3 --rescale-shown-summary false $notrees"
  # Round 14: round 11's winner with 100 gradient-boosted trees on the clip summary, their risk
  # margin averaged with the network's.
  [preset-summary-trees]="no-same-lane --hidden 32 --lstm-hidden 32 --clip-summary --summary-dropout 0.5 --independent-members 3 --summary-trees 100"
)
round12=(start hidden-100 hidden-32 layers-1 layers-3 sum lr-3e-4 no-mirror sagpool mr-gcn lanes-relative no-same-lane visible-25 no-same-lane-hidden-100)
round34=(summary summary-dropout-0.3 summary-hidden-32 summary-patience-40 summary-wd-5e-3 summary-lr-5e-4 summary-hidden-32-members-3 summary-hidden-32-sdrop-0.5)
round67=(soft-labels inverse-summary-hidden-32-sdrop-0.5 inverse-summary-hidden-32 inverse-summary-sdrop-0.5)
round8=(unbalanced preset-soft-labels preset-members-3)
round9=(val-frac-0.1 val-frac-0.25 preset-lr-5e-4 preset-patience-40)
round1112=(preset-independent-2 preset-independent-3 preset-independent-5 preset-independent-3-soft-labels)
round13=(preset-unscaled-summary preset-unscaled-summary-0.3)
round14=(preset-summary-trees)
removed=(summary-hidden-32-members-3 preset-members-3 "${round13[@]}")
names=("$@")
if [ ${#names[@]} -eq 0 ]; then
  for name in "${round12[@]}" "${round34[@]}" "${round67[@]}" "${round8[@]}" "${round9[@]}" "${round1112[@]}" "${round14[@]}"; do
    [[ " ${removed[*]} " == *" $name "* ]] || names+=("$name")
  done
fi
echo "| candidate | graphs, options | accuracy | ROC AUC | faithfulness | best epochs | seconds |"
echo "|---|---|---|---|---|---|---|"
for name in "${names[@]}"; do
  read -r graph opts <<< "${candidates[$name]}"
  start=$(date +%s)
  # --no-pixel: only the model row is read, and the pixel baseline would train once per split.
  # shellcheck disable=SC2086
  "$bin" eval --data data/selection-seed11.jsonl --splits 3 --jobs 2 --no-pixel --graph-config "$out/$graph.toml" $opts \
    --faithfulness --summary "$out/$name.json" > "$out/$name.txt" 2> "$out/$name.err"
  seconds=$(( $(date +%s) - start ))
  python3 - "$out/$name.json" "$name" "$graph ${opts:-}" "$seconds" <<'PY'
import json, statistics, sys
summary, name, opts, seconds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
row = [r for r in json.load(open(summary))["rows"] if r["name"] == "model"][0]
def cell(metric):
    values = [s[metric] for s in row["splits"]]
    return f"{statistics.mean(values):.3f}±{statistics.stdev(values):.3f}"
epochs = ", ".join(str(e) for e in row["best_epochs"])
faithful = f"{100 * row['faithfulness']['top_lowers_more']:.1f} %" if row.get("faithfulness") else "—"
print(f"| {name} | `{opts.strip()}` | {cell('accuracy')} | {cell('auc')} | {faithful} | {epochs} | {seconds} |")
PY
done
