"""``millipcd evaluate``: Traditional / DeepPoint / MilliPCD on a patch dataset -> the paper's Table 6."""

from __future__ import annotations

from millipcd.cli.types import nonneg_int, positive_int, torch_device


def register(sub) -> None:
    p = sub.add_parser("evaluate", help="Table 6 report: Traditional, DeepPoint, MilliPCD on a patch dataset",
                       description="Evaluate the coarse clouds (Traditional), DeepPoint and MilliPCD on every "
                                   "patch of a split: L1 Chamfer and exact EMD [m], medians and 90th "
                                   "percentiles. Writes REPORT/report.md, patches.csv, results.json, "
                                   "cdf_l1_chamfer.png, cdf_emd.png, gallery.png.")
    p.add_argument("--data", required=True, help="patch dataset directory")
    p.add_argument("--checkpoint", help="MilliPCD checkpoint (default: the shipped weights)")
    p.add_argument("--checkpoint-deeppoint", metavar="CKPT", help="DeepPoint checkpoint (omitted: no DeepPoint column)")
    p.add_argument("-o", "--output", required=True, metavar="REPORT", help="report folder")
    p.add_argument("--split", choices=["train", "val", "test"], default="test", help="split to evaluate (default test)")
    p.add_argument("--gallery", type=nonneg_int, default=4, help="patches in gallery.png (0: none; default 4)")
    p.add_argument("--max-patches", type=positive_int, help="evaluate only the first N patches of the split")
    p.add_argument("--seed", type=nonneg_int, default=0, help="resampling seed")
    p.add_argument("--emd-points", type=positive_int, metavar="N",
                   help="resample both clouds of a patch to N points for the exact EMD (default: the ground "
                        "truth's size; 2048 is 8x faster than 4096)")
    p.add_argument("--workers", type=positive_int, default=1, help="processes for the exact EMD (default 1)")
    p.add_argument("--device", type=torch_device, default="cpu", help="torch device (default cpu)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from millipcd.evaluate import evaluate, table6

    checkpoint = args.checkpoint
    if checkpoint is None:
        from millipcd.weights import default_checkpoint
        checkpoint = default_checkpoint()
    results = evaluate(args.data, args.output, checkpoint, args.checkpoint_deeppoint, split=args.split,
                       gallery=args.gallery, seed=args.seed, device=args.device, max_patches=args.max_patches,
                       workers=args.workers, progress=not args.quiet, emd_points=args.emd_points)
    print(table6(results["methods"]))
    from millipcd.errors import plural

    print(f"{args.output}/report.md: {plural(results['patches'], 'patch', 'patches')}, {results['wall_s']:.0f} s")
    return 0
