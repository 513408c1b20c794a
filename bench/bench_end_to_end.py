"""The recognizer end to end on 10 generated 800 x 600 textbook figures (issue target: <= 0.8 s an image).

Each image goes through what ``linknet recognize`` does to it: read and prepare the file, the
vision stages g1-h2 (:func:`linknet.pipeline.candidates`), then the structure search h3 on the
shipped default model (``linknet/models/both.pt``). Three paths on the same images in one process, in turn,
the best of the repeats of each image kept (the machine is shared, so only ratios mean much):

- ``end_to_end_10_textbook_exact``: the exact search (the shipped config's engine, what
  ``linknet recognize`` runs), against NSGA-II with its five runs batched as the reference;
- ``end_to_end_10_textbook``: NSGA-II's five runs as one batch against the same runs one after
  another (``optimize(..., batched=False)``), which must give the same solutions (checked here on
  every image: ``same_solutions``).

``optimizer_*`` are the search's share alone; ``startup_seconds`` is a fresh interpreter importing
the recognizer and loading the model, which ``linknet recognize`` pays once per call:
``per_image_with_startup`` spreads it over the 10 images.

``cli_10_textbook`` is the issue's measure itself: the wall time of one ``linknet recognize
FOLDER --out OUT --force`` call on the 10 figures (start-up, reading, writing the JSON and the
overlay, and the interpreter's exit included), divided by 10, in this process's Python; against
the same call with ``--set optimizer.engine=fast`` (NSGA-II) as the reference. By default a call
on several images runs one forked worker per core; ``one_process_seconds`` is the same call with
``--workers 1`` (everything in one process) beside it. Each call runs ``repeats + 1`` times in
turn, the fastest kept.

    python bench/bench_end_to_end.py [--quick] [--checkpoint MODEL.pt]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's linknet, not an installed one

from PIL import Image  # noqa: E402

from linknet.config import Config  # noqa: E402
from linknet.data.datasets import make_sample, split_plan  # noqa: E402
from linknet.executor import default_workers  # noqa: E402
from linknet.interface.recognize import load_default_model, prepare_image  # noqa: E402
from linknet.pipeline import candidates, load_model  # noqa: E402
from linknet.structure.optimize import candidate_edges, optimize  # noqa: E402

IMAGES = 10
SEED = 4242  # not a training seed: the figures are new to the model
STARTUP = ("import sys, time; t = time.perf_counter(); "
           "from linknet.interface.recognize import load_default_model, recognize_file; "
           "from linknet.pipeline import load_model; "
           "load_model(sys.argv[1]) if len(sys.argv) > 1 else load_default_model(); "
           "print(time.perf_counter() - t)")


def figures(folder: Path, count: int = IMAGES) -> list[Path]:
    """``count`` textbook figures of the data engine, written as PNG files into ``folder``."""
    config = Config()
    paths = []
    for k, (name, subset) in enumerate(split_plan("textbook", config, count)):
        rendering, _ = make_sample("textbook", k, subset, config, SEED)
        path = folder / f"{name}.png"
        Image.fromarray(rendering.image).save(path)
        paths.append(path)
    return paths


PATHS = ("exact", "batched", "looped")


def _recognize(model, path: Path, how: str):
    t0 = time.perf_counter()
    prep = prepare_image(path)
    cands = candidates(model, prep.grey)
    t1 = time.perf_counter()
    config = replace(model.config.optimizer, engine="exact" if how == "exact" else "fast")
    result = optimize(cands, config, seed=0, batched=how == "batched")
    t2 = time.perf_counter()
    return t2 - t0, t2 - t1, [sorted(candidate_edges(s)) for s in result.solutions]


def _startup(checkpoint: str | None) -> float:
    out = subprocess.run([sys.executable, "-c", STARTUP] + ([str(checkpoint)] if checkpoint else []), cwd=ROOT, check=True, capture_output=True,
                         text=True)
    return float(out.stdout.strip().splitlines()[-1])


CLI_PATHS = {"exact": [], "fast": ["--set", "optimizer.engine=fast"], "one_process": ["--workers", "1"]}


def _cli_seconds(folder: Path, out: Path, extra: list[str], checkpoint: str | None) -> float:
    """Wall seconds of one ``linknet recognize`` call on every image of ``folder``."""
    args = [sys.executable, "-m", "linknet", "recognize", str(folder), "--out", str(out), "--force", *extra]
    args += ["--checkpoint", str(checkpoint)] if checkpoint else []
    t0 = time.perf_counter()
    subprocess.run(args, cwd=ROOT, check=True, capture_output=True)
    return time.perf_counter() - t0


def run_cli(folder: Path, repeats: int, checkpoint: str | None = None) -> dict:
    """The ``cli_10_textbook`` row (module docstring)."""
    best = {how: float("inf") for how in CLI_PATHS}
    for r in range(repeats + 1):
        for how, extra in CLI_PATHS.items():
            best[how] = min(best[how], _cli_seconds(folder, folder.parent / f"out-{how}", extra, checkpoint))
    images = len(list(folder.glob("*.png")))
    return {"seconds": best["exact"] / images, "reference_seconds": best["fast"] / images,
            "one_process_seconds": best["one_process"] / images, "workers": default_workers(images), "images": images, "repeats": repeats + 1}


def run(quick: bool = False, checkpoint: str | None = None) -> dict:
    """Times the 10 figures (see the module docstring); ``checkpoint`` instead of the shipped model."""
    repeats = 1 if quick else 2
    model = load_model(checkpoint) if checkpoint else load_default_model()
    best = {how: [float("inf")] * IMAGES for how in PATHS}
    best_opt = {how: [float("inf")] * IMAGES for how in PATHS}
    same = True
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "figures").mkdir()
        paths = figures(Path(tmp) / "figures")
        cli = run_cli(Path(tmp) / "figures", repeats, checkpoint)
        for r in range(repeats):
            for k, path in enumerate(paths):
                found = {}
                shift = (r + k) % len(PATHS)
                for how in PATHS[shift:] + PATHS[:shift]:
                    total, opt, found[how] = _recognize(model, path, how)
                    best[how][k] = min(best[how][k], total)
                    best_opt[how][k] = min(best_opt[how][k], opt)
                same &= found["batched"] == found["looped"]
    startup = _startup(checkpoint)
    mean = {how: sum(best[how]) / IMAGES for how in PATHS}
    mean_opt = {how: sum(best_opt[how]) / IMAGES for how in PATHS}
    common = {"startup_seconds": startup, "images": IMAGES, "repeats": repeats}
    return {
        "cli_10_textbook": cli,
        "end_to_end_10_textbook_exact": {
            "seconds": mean["exact"], "reference_seconds": mean["batched"],
            "optimizer_seconds": mean_opt["exact"], "optimizer_reference_seconds": mean_opt["batched"],
            "optimizer_max_seconds": max(best_opt["exact"]),
            "per_image_with_startup": mean["exact"] + startup / IMAGES, **common},
        "end_to_end_10_textbook": {
            "seconds": mean["batched"], "reference_seconds": mean["looped"],
            "optimizer_seconds": mean_opt["batched"], "optimizer_reference_seconds": mean_opt["looped"],
            "per_image_with_startup": mean["batched"] + startup / IMAGES, "same_solutions": bool(same),
            **common}}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="one repeat")
    p.add_argument("--checkpoint", default=None, help="a model file instead of the shipped textbook model")
    args = p.parse_args(argv)
    print(json.dumps(run(quick=args.quick, checkpoint=args.checkpoint)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
