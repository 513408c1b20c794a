"""Run every benchmark in bench/ and print one JSON line (SPEC section 4).

Each ``bench/bench_*.py`` defines ``run(quick: bool) -> dict`` mapping benchmark names to
``{"seconds": s, "reference_seconds": r}`` measured side by side in the same process (these
machines are shared and noisy, so only ratios taken in one run mean anything). This script adds
``ratio = r / s`` and prints the merged object as its last line. ``bench_end_to_end`` (the
recognizer on 10 textbook figures, batched optimizer runs against the runs in a loop) needs the
shipped ``linknet/models/textbook.pt``.

    python bench/run.py [--only NAME ...] [--quick]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="*", default=None, help="module names, e.g. bench_optimize")
    p.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = p.parse_args(argv)
    sys.path.insert(0, str(HERE.parent))
    import torch

    torch.set_num_threads(1)  # the targets are "on one core"
    results = {}
    for path in sorted(HERE.glob("bench_*.py")):
        if args.only and path.stem not in args.only:
            continue
        spec = importlib.util.spec_from_file_location(path.stem, path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        for name, r in mod.run(quick=args.quick).items():
            r = dict(r)
            s, ref = r["seconds"], r.get("reference_seconds")
            r["ratio"] = (ref / s) if ref and s else None
            results[name] = r
            print(f"{name}: {json.dumps(r)}", file=sys.stderr)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
