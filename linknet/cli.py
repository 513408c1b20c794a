"""The ``linknet`` command: generate, show, import-labelme, recognize, animate.

A thin layer over the library: it parses arguments, calls library functions and prints. A user's
mistake (a :class:`~linknet.errors.LinknetError`) is printed as one line on stderr with exit
status 2; nothing else is caught.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from linknet.errors import LinknetError


def _cmd_generate(args) -> int:
    from linknet.config import load_config
    from linknet.data import generate_split

    config = load_config(args.config)
    out = generate_split(args.split, args.out, config, count=args.count, seed=args.seed, progress=True)
    print(f"wrote {out}")
    return 0


def _cmd_show(args) -> int:
    from linknet.show import contact_sheet

    out = contact_sheet(args.dataset, args.out, columns=args.columns, limit=args.limit)
    print(f"wrote {out}")
    return 0


def _cmd_import_labelme(args) -> int:
    import shutil

    from linknet.labels import import_labelme, write_label

    out = Path(args.out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    for f in args.files:
        label = import_labelme(f)
        src = (Path(f).parent / label.image)
        if not src.is_file():
            raise LinknetError(f"its image {label.image!r} does not exist", f)
        dst = out / "images" / src.name
        shutil.copyfile(src, dst)
        label = type(label)(**{**label.__dict__, "image": f"images/{src.name}"})
        write_label(out / "labels" / f"{src.stem}.json", label)
        print(f"{f} -> {out / 'labels' / (src.stem + '.json')}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="linknet", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    g = sub.add_parser("generate", help="write a synthetic SPEC dataset (textbook or sketch split)")
    g.add_argument("--split", choices=["textbook", "sketch"], required=True)
    g.add_argument("--out", required=True)
    g.add_argument("--count", type=int, default=None, help="number of images (default: the split's size)")
    g.add_argument("--seed", type=int, default=None)
    g.add_argument("--config", default=None, help="a YAML config whose generator/render sections apply")
    g.set_defaults(func=_cmd_generate)

    s = sub.add_parser("show", help="contact sheet PNG of a dataset with its labels drawn over")
    s.add_argument("dataset")
    s.add_argument("--out", required=True)
    s.add_argument("--columns", type=int, default=6)
    s.add_argument("--limit", type=int, default=None)
    s.set_defaults(func=_cmd_show)

    m = sub.add_parser("import-labelme", help="convert LabelMe annotation files into a SPEC dataset")
    m.add_argument("files", nargs="+")
    m.add_argument("--out", required=True)
    m.set_defaults(func=_cmd_import_labelme)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except LinknetError as e:
        print(f"linknet: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("linknet: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
