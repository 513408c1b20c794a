"""A contact sheet of the randomized family: 48 images with their labels drawn over (issue 15).

    python bench/randomized_sheet.py [--count 48] [--out docs/randomized.png] [--seed 0]

Writes the images as a SPEC dataset into a temporary folder
(:func:`linknet.data.datasets.generate_randomized`), then the sheet
(:func:`linknet.data.sheets.contact_sheet`), and prints the seconds an image took to draw.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from linknet.config import Config  # noqa: E402
from linknet.data.datasets import generate_randomized  # noqa: E402
from linknet.data.sheets import contact_sheet  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("--count", type=int, default=48)
    p.add_argument("--out", default=str(ROOT / "docs" / "randomized.png"))
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        data = generate_randomized(Path(tmp) / "randomized", Config(), args.count, args.seed)
        seconds = (time.perf_counter() - t0) / args.count
        print(f"wrote {contact_sheet(data, args.out, columns=8, cell=240)}; {seconds:.2f} s an image to draw")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
