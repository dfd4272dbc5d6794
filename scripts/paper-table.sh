#!/usr/bin/env bash
# The paper's comparison, reproduced (docs/evaluation.md#the-papers-comparison-scene-graphs-against-pixels):
# the paper configuration (`--preset paper`), the shipped configuration (`--preset kinematic`) and
# the pixel baseline (the DeepTL-style CNN + LSTM row of every `eval`) on 271-syn, 1043-syn,
# 96-syn and 306-syn (stratified 7:3 splits), then trained on all of 1043-syn and tested on the
# simulator variants (the stand-in for the paper's synthetic-to-real test). Simulates whatever
# data set is missing under data/, keeps every eval's output and summary in OUT, and prints the
# table in markdown.
#
# Usage: scripts/paper-table.sh [SPLITS [OUT]]   (defaults: 10 splits, data/paper-table)
# Environment: JOBS (eval --jobs, default 1), EPOCHS (eval --epochs, default 200),
# TRANSFER_SEEDS (training seeds of the transfer, default 1), SCENERISK_BIN (the binary, default
# the release build under $CARGO_TARGET_DIR or target/).
set -euo pipefail
cd "$(dirname "$0")/.."

splits=${1:-10}
out=${2:-data/paper-table}
jobs=${JOBS:-1}
epochs=${EPOCHS:-200}
transfer_seeds=${TRANSFER_SEEDS:-1}
bin=${SCENERISK_BIN:-${CARGO_TARGET_DIR:-target}/release/scenerisk}
[ -x "$bin" ] || cargo build --release -p scenerisk
mkdir -p data "$out"

sets=(271-syn 1043-syn 96-syn 306-syn)
variants=(300-five-lanes 300-stop-and-go 300-truck-heavy 300-25hz)
for set in "${sets[@]}"; do
  [ -s "data/$set.jsonl" ] || "$bin" simulate --preset "$set" --seed 7 --out "data/$set.jsonl"
done
for set in "${variants[@]}"; do
  [ -s "data/$set.jsonl" ] || "$bin" simulate --preset "$set" --seed 4242 --out "data/$set.jsonl"
done

# One eval: NAME, then its options; its table in OUT/NAME.txt, summary in OUT/NAME.json.
run() {
  local name=$1 start
  shift
  start=$(date +%s)
  "$bin" eval "$@" --jobs "$jobs" --epochs "$epochs" --summary "$out/$name.json" > "$out/$name.txt" 2> "$out/$name.err"
  echo "$name: $(( $(date +%s) - start )) s" >&2
}

for set in "${sets[@]}"; do
  # The pixel row is printed with the paper configuration's run and left out of the other.
  run "$set-paper" --data "data/$set.jsonl" --splits "$splits" --preset paper --patience 20
  run "$set-kinematic" --data "data/$set.jsonl" --splits "$splits" --preset kinematic --no-pixel
done
tests=()
for set in "${variants[@]}"; do tests+=(--test-on "data/$set.jsonl"); done
run transfer-paper --train-on data/1043-syn.jsonl "${tests[@]}" --splits "$transfer_seeds" --preset paper --patience 20
run transfer-kinematic --train-on data/1043-syn.jsonl "${tests[@]}" --splits "$transfer_seeds" --preset kinematic --no-pixel

python3 - "$out" "$splits" "$transfer_seeds" "${sets[@]}" -- "${variants[@]}" <<'PY'
import json, statistics, sys

out, splits, seeds = sys.argv[1], sys.argv[2], sys.argv[3]
rest = sys.argv[4:]
sets, variants = rest[: rest.index("--")], rest[rest.index("--") + 1 :]

def row(rows, start):
    return next(r for r in rows if r["name"].startswith(start))

def cell(r):
    def stat(metric):
        v = [s[metric] for s in r["splits"]]
        sd = f"±{statistics.stdev(v):.3f}" if len(v) > 1 else ""
        return f"{statistics.mean(v):.3f}{sd}"
    return f"{stat('accuracy')} / {stat('auc')}"

def line(name, paper_rows, kinematic_rows):
    pixel = row(paper_rows, "baseline: pixel")
    corridor = row(paper_rows, "baseline: min corridor gap")
    trees = row(paper_rows, "baseline: gradient-boosted trees")
    cells = [cell(row(paper_rows, "model")), cell(row(kinematic_rows, "model")), cell(pixel), cell(corridor), cell(trees)]
    print(f"| {name} | " + " | ".join(cells) + " |")

print(f"\n{splits} stratified 7:3 splits; accuracy / ROC AUC, mean±sd over the splits\n")
print("| data | paper configuration | shipped `kinematic` configuration | pixel CNN+LSTM (DeepTL-style) | corridor rule | gradient-boosted trees |")
print("|---|---|---|---|---|---|")
for s in sets:
    paper = json.load(open(f"{out}/{s}-paper.json"))["rows"]
    kinematic = json.load(open(f"{out}/{s}-kinematic.json"))["rows"]
    line(f"`{s}`", paper, kinematic)
print(f"\ntrained on all of `1043-syn`, {seeds} training seed(s); accuracy / ROC AUC\n")
print("| tested on | paper configuration | shipped `kinematic` configuration | pixel CNN+LSTM (DeepTL-style) | corridor rule | gradient-boosted trees |")
print("|---|---|---|---|---|---|")
paper = json.load(open(f"{out}/transfer-paper.json"))["test_sets"]
kinematic = json.load(open(f"{out}/transfer-kinematic.json"))["test_sets"]
for v, p, k in zip(variants, paper, kinematic):
    line(f"`{v}`", p["rows"], k["rows"])
PY
