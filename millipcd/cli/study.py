"""``millipcd study``: datasets A and B, MilliPCD (both decoders) and DeepPoint trained on A, Table 6 and
P/R/F on A-test and on B.
The options of the study's settings are generated from ``millipcd.workflows.study.StudyConfig``."""

from __future__ import annotations

import sys

from millipcd.cli.config_options import add_config_options, config_from_args
from millipcd.cli.types import ratio, torch_device
from millipcd.workflows.study import StudyConfig


def register(sub) -> None:
    p = sub.add_parser("study", help="the paper's comparison on simulated buildings A and B (resumable)",
                       description="Build style-A and style-B datasets, train MilliPCD (the paper's decoder, "
                                   "small preset), MilliPCD local (the shipped decoder, surface_far preset) and "
                                   "DeepPoint on A, evaluate Traditional (range-gated) / DeepPoint / MilliPCD / "
                                   "MilliPCD local on A-test and on B (unseen building): L1-ChD, EMD and "
                                   "P/R/F; writes DIR/summary.md and the reports. Rerun the same command to "
                                   "resume; completed steps are skipped.")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="study folder")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    actions = add_config_options(p, StudyConfig, "study settings (millipcd.workflows.study.StudyConfig)",
                                 types={"split_a": ratio(3), "device": torch_device})
    p.set_defaults(func=run, _config_actions=actions)


def run(args) -> int:
    from millipcd.workflows.study import run_study

    cfg = config_from_args(args, StudyConfig, args._config_actions)
    steps = run_study(args.output, cfg, command="millipcd " + " ".join(sys.argv[1:]), progress=not args.quiet)
    for name, rec in steps.items():
        if not name.startswith("_"):
            took = "skipped (complete)" if rec["skipped"] else f"{rec['wall_s']:.0f} s"
            print(f"{name}: {took}")
    print(f"{args.output}/summary.md")
    return 0
