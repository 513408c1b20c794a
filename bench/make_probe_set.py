"""Write a probe set: generated images of one probe family, for evaluation only.

    python bench/make_probe_set.py [--family plot_dashed_frame] [--count 36] [--out data/probe-FAMILY]

A probe family is in no split (linknet.data.render.PROBE_FAMILIES): plot_dashed_frame draws
four- and six-bars as a plotting library would, thin lines, small dot markers, the frame a dashed
line between the pivots and no ground symbols. Evaluate a model on it with
``python evaluate.py --data data/probe-plot_dashed_frame``.
"""
import argparse

from linknet.config import Config
from linknet.data.datasets import generate_probe_set
from linknet.data.render import PROBE_FAMILIES

MECHANISMS = ("fourbar-crank-rocker", "fourbar-double-rocker", "watt1", "watt2", "stephenson1", "stephenson2")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--family", choices=PROBE_FAMILIES, default=PROBE_FAMILIES[0])
    p.add_argument("--count", type=int, default=36)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="default: data/probe-FAMILY")
    args = p.parse_args(argv)
    out = generate_probe_set(args.family, args.out or f"data/probe-{args.family}", Config(), MECHANISMS,
                             args.count, args.seed)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
