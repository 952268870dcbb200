#!/usr/bin/env bash
# How millipcd/weights/millipcd_surface_sim_AB.pt (weights 0.4.0) was made (see millipcd/weights/MODEL_CARD.md),
# on the project's 2-core CPU machine, with the simulator after the realism issue (#16: receiver impairments,
# through-wall returns, world-fixed diffuse scatter): about 25 min of simulation and patch cutting for the 90 rooms
# (2 workers, 13-17 s a room), 10-15 min of training, 10 min of held-out scans, 10-20 min of patch evaluation.
# Every step resumes (or is skipped) when run again.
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

# the local surface decoder (preset surface), 30 epochs; the shipped weights are the last epoch (last.pt), not
# best.pt (validation F@0.2 peaked at epoch 15, 0.562, against 0.545 at 30 on 27 noisy validation patches,
# while validation precision kept rising, 0.75 -> 0.81; the model card has both on the held-out scans)
$M train --data $R/sAB -o $R/train_surface --preset surface --epochs 30 --batch-size 8 --lr 1e-3 --val-every 3

.venv/bin/python -c "
from millipcd.weights import pack
pack('$R/train_surface/last.pt', 'millipcd/weights/millipcd_surface_sim_AB.pt', '$R/sAB', weights_version='0.4.0',
     ground_truth_max_range_m=5.0, selected='the last epoch (30) of the fixed-length run')"

# rooms no dataset used (seeds 90001/90002 of both styles) and the built-ins, whole scans, against the coarse cloud
.venv/bin/python benchmarks/heldout_scans.py --out $R/heldout --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt
# the patches of the test rooms (A and B), with the coarse cloud range-gated beside them
$M evaluate --data $R/sAB --split test --checkpoint millipcd/weights/millipcd_surface_sim_AB.pt -o $R/eval_AB --emd-points 2048 --workers 2
