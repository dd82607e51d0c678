#!/usr/bin/env bash
# Convert CapacitiveSensingDataset walks (OpenSense files + belt GRF) into contract bags with
# `exo import opensense`. Usage: scripts/capacitive_bags.sh DATASET_DIR OUT_DIR [START END]
#   DATASET_DIR holds SubNN/CSBaseline/ and subjects.csv (e.g. ../shared/realdata/capacitive_walk)
#   START END: window of file time to keep, s (default 0 20: the standing start and ~16 strides)
# Writes OUT_DIR/subNN (bag) and OUT_DIR/subNN.yaml (starter config, calibrated mountings).
set -euo pipefail
data="$1"; out="$2"; start="${3:-0}"; end="${4:-20}"
exo="$(dirname "${BASH_SOURCE[0]}")/../.venv/bin/exo"
mkdir -p "$out"
tail -n +2 "$data/subjects.csv" | while IFS=, read -r sub _age height mass _rest; do
    nn=$(printf '%02d' "$sub"); dir="$data/Sub$nn/CSBaseline"; base="$dir/OpenSim_Sub${nn}_CSBaseline"
    [ -d "$dir" ] || continue
    rm -rf "$out/sub$nn" "$out/sub$nn.yaml"
    "$exo" import opensense --accel "${base}_Accel.trc" --gyro "${base}_Gyro.trc" \
        --orientations "${base}_Orientations.sto" --grf "${base}_GRF.mot" \
        --mass "$mass" --height "$height" --window "$start" "$end" --align-belts \
        --out "$out/sub$nn"
done
