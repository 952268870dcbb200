#!/usr/bin/env bash
# How millipcd/weights/millipcd_surface_sim_AB.pt (weights 0.6.0) was made (see millipcd/weights/MODEL_CARD.md),
# on the project's 2-core CPU machine, with the rough-room simulator (fitted roughness, multi-part furniture,
# clutter): about 55 min of simulation and patch cutting for the 90 rooms (2 workers, 15-40 s a room beside other
# jobs), 45 min of training, 15 min of held-out scans. Every step resumes (or is skipped) when run again.
set -euo pipefail
cd "$(dirname "$0")/.."
M=.venv/bin/millipcd
R=${RUNS:-runs}
# half-overlapping 250-frame patches of 10 s scans (2 chirp loops), ground truth within 5 m of a pose, 2048 coarse
# points within 5 m of a pose (the range the ground truth covers) -> 4096 ground-truth points; rooms split 8:1:1
PATCH="--poses 250 --stride 125 --patches-per-room 2 --loops 2 --gt-max-range 5 --input-points 2048 --output-points 4096 --input-max-range 5"

$M dataset build -o $R/sA --style A --rooms 50 --seed 0 $PATCH --workers 2
$M dataset build -o $R/sB --style B --rooms 40 --seed 0 $PATCH --workers 2
$M dataset merge $R/sA $R/sB -o $R/sAB

# the local surface decoder (preset surface) with 16 of its 32 children reaching ±2.0 m x ±2.5 m (far_children:
# the floor, ceiling and walls further from an echo), 30 epochs; the shipped weights are the last epoch (last.pt),
# shipped with keep threshold 0.5 (the training threshold): on the validation patches F@0.2 0.777 / 0.750 / 0.700
# at 0.5 / 0.6 / 0.7 (model card)
$M train --data $R/sAB -o $R/train_far --preset surface --epochs 30 --batch-size 8 --lr 1e-3 --val-every 3 \
    --model-option children=32 --model-option far_children=16

.venv/bin/python -c "
from millipcd.weights import pack
pack('$R/train_far/last.pt', 'millipcd/weights/millipcd_surface_sim_AB.pt', '$R/sAB', model_options={'keep_threshold': 0.5},
     weights_version='0.6.0', ground_truth_max_range_m=5.0,
     selected='the last epoch (30) of the fixed-length run; keep threshold 0.5, chosen on the validation split')"
# the threshold on the validation patches (27): --keep-threshold is an inference setting, packed copies compare it
$M evaluate --data $R/sAB --split val -o $R/val --emd-points 256 --gallery 0

# rooms no dataset used (seeds 90001-90004 of both styles) and the five built-ins, whole scans, against the coarse cloud
.venv/bin/python benchmarks/heldout_scans.py --out $R/heldout --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt
# the patches of the test rooms (A and B), with the coarse cloud range-gated beside them
$M evaluate --data $R/sAB --split test --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt -o $R/eval_AB --emd-points 2048 --workers 2
