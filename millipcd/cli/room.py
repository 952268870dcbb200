"""``millipcd room list`` · ``room builtin NAME -o DIR`` ·
``room generate --seed S [--style A|B] [--clutter D] -o DIR``: write scene folders (docs/CONTRACTS.md)
from the built-in rooms or the seeded generator."""

from __future__ import annotations

from millipcd.cli.config_options import hidden_alias
from millipcd.cli.types import float_in, nonneg_int


def register(sub):
    p = sub.add_parser("room", help="synthetic indoor rooms (scene folders)")
    rs = p.add_subparsers(dest="room_command", metavar="ROOM_COMMAND", required=True)
    ls = rs.add_parser("list", help="list the built-in rooms")
    ls.set_defaults(func=run_list)
    b = rs.add_parser("builtin", help="write a built-in room")
    b.add_argument("name", help="built-in room name (see `millipcd room list`)")
    b.add_argument("-o", "--output", required=True, help="output scene folder")
    hidden_alias(b, "--out", "--output")
    b.add_argument("--no-preview", action="store_true", help="skip preview.png")
    b.set_defaults(func=run_builtin)
    g = rs.add_parser("generate", help="write a random room from a seed")
    g.add_argument("--seed", type=nonneg_int, required=True, help="random seed (>= 0); the same seed gives the same room")
    g.add_argument("--style", choices=["A", "B"], default="A", help="A: modern office, B: older concrete building")
    g.add_argument("--clutter", type=float_in(0.0), default=None,
                   help="density of small objects on desks and floor "
                        "(0 = none; default scenes.clutter.CLUTTER_DEFAULT)")
    g.add_argument("-o", "--output", required=True, help="output scene folder")
    hidden_alias(g, "--out", "--output")
    g.add_argument("--no-preview", action="store_true", help="skip preview.png")
    g.set_defaults(func=run_generate)


def _write(room, args):
    room.save(args.output, preview=not args.no_preview)
    d = room.dimensions
    tris = sum(len(m.faces) for m in room.meshes.values())
    print(f"{args.output}: {room.name}, {d['length_m']:.2f} x {d['width_m']:.2f} x {d['height_m']:.2f} m, "
          f"{len(room.objects)} objects, {len(room.meshes)} material groups, {tris} triangles, "
          f"{len(room.ground_truth[0])} ground-truth points")


def run_list(args):
    from scenes.builtin import BUILTINS

    for name, fn in BUILTINS.items():
        print(f"{name:24s} {' '.join((fn.__doc__ or '').split()).split(':')[0].split(';')[0]}")


def run_builtin(args):
    from scenes.builtin import builtin

    _write(builtin(args.name), args)


def run_generate(args):
    from scenes.clutter import CLUTTER_DEFAULT
    from scenes.generate import generate

    _write(generate(args.seed, args.style, CLUTTER_DEFAULT if args.clutter is None else args.clutter), args)
