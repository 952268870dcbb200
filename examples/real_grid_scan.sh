#!/usr/bin/env bash
# The real IWR6843ISK grid scan end to end: import -> aperture image -> depth-camera ground truth -> the
# shipped network -> the same scene simulated along the same grid -> compare.png and metrics.json.
#
#   examples/real_grid_scan.sh OUT [HxS]
#
# Run from the checkout after the README set-up (the `millipcd` command on PATH, or .venv/bin/millipcd).
# The recording is read from ../shared/testdata/real_captures/iwr6843isk_sar_grid_zhuoming34 next to the
# checkout (override with MILLIPCD_GRID_RECORDING=DIR). HxS keeps the centre H stops and S vertical
# positions of the 3 x 64 grid (e.g. 3x16 for a quick run; the tests use it); the default is all 192.
# Writes OUT/scan.capture.h5, coarse.ply, dense.ply, depth.ply (radar frame of the array centre: +x
# boresight, +y left, +z up), sim.capture.h5, compare.png and metrics.json. A few minutes on 2 CPU cores.
set -euo pipefail
if [ $# -lt 1 ] || [ $# -gt 2 ]; then
    echo "usage: $0 OUT [HxS]" >&2
    exit 2
fi
OUT=$1
POSITIONS=${2:-}
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
REC=${MILLIPCD_GRID_RECORDING:-$HERE/../shared/testdata/real_captures/iwr6843isk_sar_grid_zhuoming34}
if [ ! -d "$REC/sardata" ]; then
    echo "$0: $REC/sardata: no such recording (expected ../shared next to the checkout)" >&2
    exit 1
fi
MILLIPCD=${MILLIPCD:-millipcd}
if ! command -v "$MILLIPCD" > /dev/null; then
    MILLIPCD=$HERE/.venv/bin/millipcd
fi
mkdir -p "$OUT"
EXTRA=()
RAYS=20000
if [ -n "$POSITIONS" ]; then
    EXTRA=(--positions "$POSITIONS")
    RAYS=5000
fi
"$MILLIPCD" hw import-grid "$REC/sardata" -o "$OUT/scan.capture.h5" --overwrite "${EXTRA[@]}"
"$MILLIPCD" hw grid-scan "$OUT/scan.capture.h5" --recording "$REC" -o "$OUT" --rays "$RAYS" --quiet
echo "$OUT: scan.capture.h5 coarse.ply dense.ply depth.ply sim.capture.h5 compare.png metrics.json"
