#!/usr/bin/env bash
# How millipcd/weights/millipcd_surface_sim_AB.pt (weights 0.8.0) was made (see millipcd/weights/MODEL_CARD.md),
# on the project's 2-core CPU machine, with the simulator of this checkout (rough rooms, multi-part furniture,
# clutter, the IF high-pass filter): about 30 min of simulation and patch cutting for the 138 rooms (2 workers,
# 10-15 s a room), 20 min of training, 15 min of held-out scans. Every step resumes (or is skipped) when run again.
set -euo pipefail
cd "$(dirname "$0")/.."
M=.venv/bin/millipcd
R=${RUNS:-runs}
# half-overlapping 250-frame patches of 10 s scans (2 chirp loops), ground truth within 5 m of a pose, 2048 coarse
# points within 5 m of a pose (the range the ground truth covers) -> 4096 ground-truth points; rooms split 8:1:1.
# The radar is held anywhere from 0.5 to 1.8 m above the floor: trained on one band of heights, a network puts
# the floor where the band had it rather than where the returns do.
PATCH="--poses 250 --stride 125 --patches-per-room 2 --loops 2 --gt-max-range 5 --input-points 2048 --output-points 4096 --input-max-range 5 --height-range 0.5 1.8"

$M dataset build -o $R/nA --style A --rooms 50 --seed 0 $PATCH --workers 2
$M dataset build -o $R/nB --style B --rooms 40 --seed 0 $PATCH --workers 2
$M dataset build -o $R/hA --style A --rooms 26 --seed 1 $PATCH --workers 2
$M dataset build -o $R/hB --style B --rooms 22 --seed 1 $PATCH --workers 2
[ -e $R/nAll/dataset.json ] || $M dataset merge $R/nA $R/nB $R/hA $R/hB -o $R/nAll

# the local surface decoder (preset surface) with 16 of its 32 children reaching ±2.0 m x ±2.5 m (far_children:
# the floor, ceiling and walls further from an echo), 30 epochs; the shipped weights are the last epoch (last.pt),
# shipped with keep threshold 0.5 (the training threshold), chosen on the validation patches of weights 0.7.0
# (F@0.2 0.769 / 0.727 / 0.683 at 0.5 / 0.6 / 0.7; model card)
[ -e $R/scratch/last.pt ] || $M train --data $R/nAll -o $R/scratch --preset surface --epochs 30 --batch-size 8 \
    --lr 1e-3 --val-every 3 --model-option children=32 --model-option far_children=16

.venv/bin/python -c "
from millipcd.weights import pack
pack('$R/scratch/last.pt', 'millipcd/weights/millipcd_surface_sim_AB.pt', '$R/nAll', model_options={'keep_threshold': 0.5},
     weights_version='0.8.0', ground_truth_max_range_m=5.0,
     selected='the last epoch (30) of the fixed-length run; keep threshold 0.5, chosen on the validation split')"
# the threshold on the validation patches: --keep-threshold is an inference setting, packed copies compare it
$M evaluate --data $R/nAll --split val -o $R/val --emd-points 256 --gallery 0

# rooms no dataset used (seeds 90001-90004 of both styles) and the five built-ins, whole scans, against the coarse
# cloud; then four of them with the radar held low (0.5-0.8 m)
.venv/bin/python benchmarks/heldout_scans.py --out $R/heldout --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt
.venv/bin/python benchmarks/heldout_scans.py --out $R/heldout_low --height-range 0.5 0.8 --no-layout \
    --rooms A:90001 B:90001 small_office grid_scan_office --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt
# the patches of the test rooms (A and B), with the coarse cloud range-gated beside them
$M evaluate --data $R/nAll --split test --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt -o $R/eval_AB --emd-points 2048 --workers 2
