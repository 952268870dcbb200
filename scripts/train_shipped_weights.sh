#!/usr/bin/env bash
# How millipcd/weights/millipcd_small_sim_A.pt (weights 0.2.0) was made (see millipcd/weights/MODEL_CARD.md),
# on the project's 2-core CPU machine, shared with other jobs: ~1.5 h of simulation (2 workers), then the
# study (MilliPCD and DeepPoint training, evaluation on A-test and B; README "Results"). Every step resumes
# (or is skipped) when run again.
# (The release's data was built in passes over the same folders — 16 rooms first, with 10 m ground truth,
# re-cut to 5 m, then extended to 40 rooms — which gives the same patches as this single pass.)
set -euo pipefail
cd "$(dirname "$0")/.."
M=.venv/bin/millipcd
R=${RUNS:-runs}

# 40 style-A rooms, one 15 s scan each (750 frames = 3 x 250, 2 chirp loops), half-overlapping 250-frame
# patches (stride 125: 5 per room), ground truth within 5 m; rooms split 8:1:1 by index -> 160 train, 20 val, 20 test patches
$M dataset build -o $R/simA --style A --rooms 40 --poses 250 --stride 125 --patches-per-room 3 --loops 2 \
    --gt-max-range 5 --workers 2
# 3 style-B rooms, all test: the unseen building (15 patches)
$M dataset build -o $R/simB --style B --rooms 3 --poses 250 --stride 125 --patches-per-room 3 --loops 2 \
    --gt-max-range 5 --split 0:0:1 --seed 100

# MilliPCD (small preset) and DeepPoint, 80 epochs each on A's train rooms; both evaluated on A-test and B;
# then the ablations (README "Results"; outputs_* and poses_* re-cut A's captures, nothing is simulated again)
$M study -o $R/study --data-a $R/simA --data-b $R/simB --epochs 80 --epochs-deeppoint 80 --lr 3e-4 \
    --batch-size 8 --workers 2 \
    --ablations no_score poses_750 poses_500 outputs_1024 fractional normalised outputs_4096

.venv/bin/python -c "
from millipcd.weights import pack
pack('$R/study/run_millipcd/best.pt', 'millipcd/weights/millipcd_small_sim_A.pt', '$R/simA', weights_version='0.2.0',
     ground_truth_max_range_m=5.0)"
