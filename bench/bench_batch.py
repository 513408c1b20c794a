"""Batch throughput of ``linknet recognize``: 40 generated figures, in this process, on 2 local
worker processes and on a 2-worker Dask ``LocalCluster``, side by side in one run.

Each path recognizes the same images with the shipped textbook model through
:func:`linknet.interface.recognize.recognize_files` (what ``linknet recognize DIR --out OUT
[--workers 2 | --scheduler ...]`` runs), into its own output folder, and the outputs of the three
are checked byte for byte (``same_outputs``). The serial path on one torch thread (what one
worker does) is the reference: ``ratio`` is the speed-up (on 2 cores, close to 2 is the most
there is, and ``cpu_ceiling`` says what two processes of a pure-Python loop gain here at
the time); ``serial_all_threads_seconds`` is the serial path with torch's default threads (what
``linknet recognize`` without ``--workers`` gets). The cluster's start-up (fresh interpreters
importing torch) is timed apart (``startup_seconds``) and counted in ``seconds``.

    python bench/bench_batch.py [--quick] [--images N]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's linknet, not an installed one

import torch  # noqa: E402

from linknet.config import Config  # noqa: E402
from linknet.data.datasets import generate_split  # noqa: E402
from linknet.executor import make_executor  # noqa: E402
from linknet.interface.recognize import expand_inputs, load_default_model, recognize_files  # noqa: E402

IMAGES = 40
SEED = 5151  # not a training seed: the figures are new to the model


def _spin(n: int = 20_000_000) -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i
    return time.perf_counter() - t0


def cpu_ceiling(workers: int = 2) -> float:
    """How much faster ``workers`` processes get a pure-Python loop done than one: the most any
    parallel path can gain on this machine right now (2 on two free cores; less where the cores
    are hyperthreads of one or shared with other work)."""
    import multiprocessing

    alone = _spin()
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        pool.map(_spin, [1000] * workers)  # started
        t0 = time.perf_counter()
        pool.map(_spin, [20_000_000] * workers)
        together = time.perf_counter() - t0
    return workers * alone / together


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _batch(model, images, out: Path, **spec) -> tuple[float, float, int]:
    """``(seconds in all, seconds to start the executor, images done)``."""
    t0 = time.perf_counter()
    with make_executor(**spec) as executor:
        started = time.perf_counter() - t0
        done = sum(image.status == "done" for image in recognize_files(model, images, out, executor=executor))
    return time.perf_counter() - t0, started, done


def run(quick: bool = False, count: int | None = None) -> dict:
    count = count or (12 if quick else IMAGES)
    model = load_default_model("textbook")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = generate_split("textbook", tmp / "data", Config(), count=count, seed=SEED, progress=False)
        images = expand_inputs([Path(data) / "images"])
        threads = torch.get_num_threads()
        threaded, _, _ = _batch(model, images, tmp / "threaded", workers=1)
        torch.set_num_threads(1)
        serial, _, done = _batch(model, images, tmp / "serial", workers=1)
        torch.set_num_threads(threads)
        pool, pool_start, pool_done = _batch(model, images, tmp / "pool", workers=2)
        results = {f"batch_{count}_pool2": {"seconds": pool, "reference_seconds": serial,
                                            "startup_seconds": pool_start, "images": count, "done": pool_done,
                                            "same_outputs": _tree(tmp / "pool") == _tree(tmp / "serial")}}
        try:
            cluster, cluster_start, cluster_done = _batch(model, images, tmp / "cluster", scheduler="local",
                                                          workers=2)
        except Exception as e:  # no 'cluster' extra: the pool's number stands alone
            print(f"bench_batch: no LocalCluster ({e})", file=sys.stderr)
        else:
            results[f"batch_{count}_localcluster2"] = {
                "seconds": cluster, "reference_seconds": serial, "startup_seconds": cluster_start,
                "images": count, "done": cluster_done,
                "same_outputs": _tree(tmp / "cluster") == _tree(tmp / "serial")}
        ceiling = cpu_ceiling(2)
        for r in results.values():
            r["cpu_ceiling"] = ceiling
            r["serial_done"] = done
            r["serial_all_threads_seconds"] = threaded
            r["threads"] = threads
            r["seconds_per_image"] = r["seconds"] / count
            r["serial_seconds_per_image"] = serial / count
    return results


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="12 images instead of 40")
    p.add_argument("--images", type=int, default=None)
    args = p.parse_args(argv)
    results = run(args.quick, args.images)
    for name, r in results.items():
        r["ratio"] = r["reference_seconds"] / r["seconds"]
        print(f"{name}: {json.dumps(r)}", file=sys.stderr)
    print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
