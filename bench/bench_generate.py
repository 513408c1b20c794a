"""Benchmark: generating the 135-image textbook split (mechanisms, drawing, PNG + JSON) on one core.

Target: under 15 s. There is no reference implementation to race, so ``reference_seconds`` is
None; ``cpu_seconds`` (process time) is given beside the wall time because the machines are shared.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path


def run(quick: bool) -> dict:
    import linknet.data.render  # noqa: F401  (imports are not part of the measured work)
    import linknet.mechanics.generator  # noqa: F401
    from linknet.config import Config
    from linknet.data.datasets import generate_split, split_plan

    config = Config()
    images = len(split_plan("textbook", config))
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        generate_split("textbook", Path(tmp) / "textbook", config, progress=False)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"generate_textbook_split": {"seconds": wall, "cpu_seconds": cpu, "reference_seconds": None,
                                        "images": images, "target_seconds": 15}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats, as bench/run.py --quick")
    args = p.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    print(json.dumps(run(quick=args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
