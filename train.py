"""Train linknet's detectors: ``python train.py --config configs/textbook.yaml``.

Trains the joint detector (g1) on the split's training subsets and the body detector (g2) by
stacked 5-fold learning, logs losses and validation PR curves on the held-out test subsets to
TensorBoard (``tensorboard --logdir runs``), and writes one checkpoint holding every detector's
weights and the resolved config. Flags override the YAML: ``--set joints.method=csvm``.
"""

from __future__ import annotations

import argparse
import sys
import time

import yaml

from linknet.config import load_config
from linknet.errors import LinknetError
from linknet.training import run_training


def parse_overrides(items: list[str]) -> dict:
    out = {}
    for item in items:
        if "=" not in item:
            raise LinknetError(f"--set takes KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        out[key.strip()] = yaml.safe_load(value)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=None, help="YAML config (default: built-in defaults)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    args = p.parse_args(argv)
    try:
        config = load_config(args.config, parse_overrides(args.set))
        t0 = time.time()
        summary = run_training(config, progress=True)
    except LinknetError as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    for key, value in summary.items():
        print(f"{key}: {value}")
    print(f"done in {time.time() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
