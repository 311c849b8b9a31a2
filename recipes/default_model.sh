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
RUN="$WORK/s14"
mkdir -p "$RUN" "$ROOT/models"

[ -f "$RUN/world/database/prompts.json" ] || "$NFDT" synth --out "$RUN/world" --seed 1 \
  --subjects 420 --heldout 20 --unit-prompts --expressions 62 --sequences 0 --eval-subjects 0
"$NFDT" datagen --template "$RUN/world/template/rig" --database "$RUN/world/database" \
  --truth "$RUN/world/truth" \
  --out "$RUN/dataset" --threads 2 --quiet

"$NFDT" train --dataset "$RUN/dataset" --template-rig "$RUN/world/template/rig" \
  --out "$ROOT/models/default.nfdt" --checkpoint "$RUN/default-s15.ckpt" --resume \
  --log "$ROOT/models/default.csv" --plot "$ROOT/models/default.png" \
  --width 64 --blocks 3 --heads 4 --mlp-ratio 2 --attention induced --inducing 64 --delta-skip --correction-gate 0.3 --position-bands 6 --linear-map --identity-code \
  --vertex-codes --identity-rank 48 --weight-average 0.999 \
  --identity-prior 64 --identity-prior-ridge 0.01 --prior-input \
  --vertex-subset 384 --batch 8 --epochs 120 --samples-per-epoch 1024 \
  --consensus-fraction 0.75 --prompt-sheet "$RUN/world/database/prompts.json" \
  --lr 3e-4 --final-lr 0.05 --warmup 100 --validation-samples 48 \
  --seed 1 --threads 1 --device cpu \
  --notes "recipes/default_model.sh"
