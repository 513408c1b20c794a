"""Study: the pin network trained longer, fused with each shipped model's HOG detector.

    python bench/study_pin_epochs.py EPOCHS OUT_DIR [--images N] [--net NET.pt]

Trains the learned pin detector of the shipped models' config with ``learned.epochs = EPOCHS``
(on two threads, as ``train.threads: 2`` makes train.py) and writes ``OUT_DIR/net.pt``; then, for
each shipped model, refits the fusion of its HOG detector and the new network on the split's
training images (as train.py does) and writes ``OUT_DIR/textbook.pt`` and ``OUT_DIR/sketch.pt``
for ``evaluate.py --checkpoint`` (the pair verifier, SVM8 and the calibration are the shipped
model's, trained on the old network's candidates). ``--images``: the randomized images it learns
from (``learned.images``; default the config's). ``--net``: take this network instead of
training one.
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.study_drawn_frame import _working  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.pipeline import fuse_joints, save_model, train_pin_network  # noqa: E402
from linknet.training import load_training_data  # noqa: E402
from linknet.vision.learned import LearnedJointDetector  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("epochs", type=int)
    p.add_argument("out")
    p.add_argument("--images", type=int, default=None, help="randomized images to learn from (learned.images)")
    p.add_argument("--net", help="a trained network's state (OUT_DIR/net.pt of an earlier run)")
    args = p.parse_args(argv)
    torch.set_num_threads(2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    net = None
    for style in ("textbook", "sketch"):
        model = load_default_model(style)
        learned = replace(model.config.learned, epochs=args.epochs)
        if args.images:
            learned = replace(learned, images=args.images)
        config = replace(model.config, learned=learned)
        if net is None and args.net:
            net = LearnedJointDetector.from_state(torch.load(args.net, map_location="cpu", weights_only=True))
        elif net is None:
            t0 = time.perf_counter()
            net = train_pin_network(config, progress=True)
            torch.save(net.to_state(), out / "net.pt")
            print(f"network: {args.epochs} epochs, final loss {net.training['final_loss']:.3f}, "
                  f"{time.perf_counter() - t0:.0f} s")
        net.nms_radius = config.joints.nms_radius
        train, _ = load_training_data(config)
        images, labels = zip(*(_working(s.image_path, s.label) for s in train))
        fused = fuse_joints(model.joints.hog, net, list(images), list(labels), config, progress=True)
        print(f"{style}: fusion {np.round(model.joints.weights, 3).tolist()} -> {np.round(fused.weights, 3).tolist()}")
        save_model(replace(model, config=config, joints=fused), out / f"{style}.pt")
    print(f"wrote {out}/textbook.pt and {out}/sketch.pt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
