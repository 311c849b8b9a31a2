#!/bin/sh
# One command for the committed default model (models/default.nfdt):
#   recipes/default_model.sh [BUILD_DIR] [WORK_DIR]
# synthetic world -> dataset (datagen) -> nfdt train -> models/default.nfdt.
# Sized for 2 CPU cores in under an hour in all (see recipes/README.md);
# every step resumes, so a killed run continues where it stopped.
set -eu
BUILD=${1:-build}
WORK=${2:-recipe-work}
NFDT="$BUILD/training/nfdt"
ROOT=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$WORK" "$ROOT/models"

# The default world's template and its 20 held-out people (seed 1), with 400
# training people instead of 100: what the network must learn is how a face's
# shape sets its way of moving, and that needs many faces more than many
# expressions of each (measured: 160 people x 12 expressions beat 34 x 50).
# Every person performs the same 36 prompts (the world's default, as in a
# capture session), each in their own way, which lets training below put the
# prompt's consensus on the template side; synth writes the session's prompt
# sheet as database/prompts.json.
[ -f "$WORK/world/database/prompts.json" ] || "$NFDT" synth --out "$WORK/world" --seed 1 \
  --subjects 420 --heldout 20 --expressions 36 --sequences 0 --eval-subjects 0
"$NFDT" datagen --template "$WORK/world/template/rig" --database "$WORK/world/database" \
  --truth "$WORK/world/truth" \
  --out "$WORK/dataset" --threads 2 --quiet

# CPU default model: width 64, 3 blocks, induced attention (m = 64; full
# attention serves 3.7x fewer frames per second at 1k vertices on CPU),
# random subsets of 384 vertices per sample, delta-skip output with its
# correction gated to where the template moves (0.3 mm), 6 Fourier position
# bands, 120 epochs of 1024 samples on one thread (123k samples at 87
# samples/s measured: 24 min; one thread beats two at this size). Half the
# samples take their prompt's consensus (the mean T* over the training
# people) as the template side, so the network learns a
# person's own way of moving from their neutral instead of reading it from T*
# (a 15-epoch probe on 200 people: 0.95x / 0.90x delta on the eval set's
# static / sequence rows, against 1.03x / 1.01x without). Since session 11
# also a learned code per template vertex, a 48-number identity part of the
# per-vertex map and a moving average of the weights as the model (two
# seeds: 1-3% lower eval error than without; models/README.md). Since
# session 12 the consensus is the template rig posed by the prompt sheet
# (how the template itself performs each prompt) rather than the mean T*,
# and the identity code pools the whole neutral even on vertex subsets.
"$NFDT" train --dataset "$WORK/dataset" --template-rig "$WORK/world/template/rig" \
  --out "$ROOT/models/default.nfdt" --checkpoint "$WORK/default.ckpt" --resume \
  --log "$ROOT/models/default.csv" --plot "$ROOT/models/default.png" \
  --width 64 --blocks 3 --heads 4 --mlp-ratio 2 --attention induced --inducing 64 --delta-skip --correction-gate 0.3 --position-bands 6 --linear-map --identity-code \
  --vertex-codes --identity-rank 48 --weight-average 0.999 \
  --vertex-subset 384 --batch 8 --epochs 120 --samples-per-epoch 1024 \
  --consensus-fraction 0.75 --prompt-sheet "$WORK/world/database/prompts.json" \
  --lr 1e-3 --final-lr 0.05 --warmup 100 --validation-samples 48 \
  --seed 1 --threads 1 --device cpu \
  --notes "recipes/default_model.sh"
