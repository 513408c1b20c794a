"""The ``linknet`` command: generate, show, import-labelme, recognize, animate, export.

A thin layer over the library: it parses arguments, calls library functions and prints. A user's
mistake (a :class:`~linknet.errors.LinknetError`) is printed as one line on stderr with exit
status 2; nothing else is caught. Every command names all it will write before it starts, and
refuses (one line, nothing written) an output that would overwrite one of its inputs or another
of its outputs, or that lies where nothing can be written.
"""

from __future__ import annotations

import argparse
import atexit
import gc
import sys
from pathlib import Path

from linknet.errors import LinknetError
from linknet.interface import DEFAULT_STYLE, STYLES

# Each command imports what it needs inside its own function: `linknet --help`, `show` and
# `export` then start in a fraction of a second instead of loading torch, kornia and pymoo.

# At exit the interpreter's last garbage collections walk every object torch, scipy and kornia
# made: 0.5-1 s of a `linknet recognize` call. Frozen objects are left to the process's end.
atexit.register(gc.freeze)


def _cmd_generate(args) -> int:
    from linknet.config import load_config
    from linknet.data.datasets import generate_randomized, generate_split
    from linknet.fileio import ensure_dir

    out = Path(args.out)
    # generate replaces its --out folder whole: only ever an empty one or an earlier dataset
    if out.is_dir() and any(out.iterdir()) and not (out / "dataset.json").is_file():
        raise LinknetError("is a folder that holds files and is no generated dataset; generate replaces "
                           "its --out folder whole (choose a new or empty folder)", out)
    if out.exists() and not out.is_dir():
        raise LinknetError("exists and is not a folder", out)
    ensure_dir(out.parent)
    config = load_config(args.config)
    if args.split == "randomized":
        if args.count is None:
            raise LinknetError("the randomized family has no fixed size: give --count", "--count")
        out = generate_randomized(out, config, args.count, seed=args.seed or 0, progress=True)
    else:
        out = generate_split(args.split, out, config, count=args.count, seed=args.seed, progress=True)
    print(f"wrote {out}")
    return 0


def _cmd_show(args) -> int:
    from linknet.data.sheets import contact_sheet
    from linknet.fileio import check_outputs, ensure_dir

    dataset = Path(args.dataset)
    inputs = [p for sub in ("images", "labels") for p in sorted((dataset / sub).glob("*"))]
    check_outputs([(args.out, None)], inputs)
    ensure_dir(Path(args.out).parent)
    if Path(args.out).is_dir():
        raise LinknetError("is a folder; --out names the contact sheet PNG", args.out)
    out = contact_sheet(args.dataset, args.out, columns=args.columns, limit=args.limit,
                        per_subset=args.per_subset)
    print(f"wrote {out}")
    return 0


def _cmd_import_labelme(args) -> int:
    import os
    import shutil

    from linknet.data.labels import import_labelme, write_label
    from linknet.fileio import check_outputs, ensure_dir

    out = Path(args.out)
    ensure_dir(out)
    labels = []
    for f in args.files:
        label = import_labelme(f)
        src = (Path(f).parent / label.image)
        if not src.is_file():
            raise LinknetError(f"its image {label.image!r} does not exist", f)
        labels.append((f, src, label))
    # every file is read and every name known before the first is written
    outputs = [(out / "labels" / f"{src.stem}.json", f) for f, src, _ in labels]
    # an image already in place (--out is the folder it came from) is kept, not copied onto itself
    copies = [(out / "images" / src.name, f) for f, src, _ in labels
              if not (out / "images" / src.name).exists() or not os.path.samefile(src, out / "images" / src.name)]
    check_outputs(outputs + copies, [*args.files, *(src for _, src, _ in labels)])
    ensure_dir(out / "images")
    for f, src, label in labels:
        dst = out / "images" / src.name
        if not dst.exists() or not os.path.samefile(src, dst):
            try:
                shutil.copyfile(src, dst)
            except OSError as e:
                raise LinknetError(f"cannot copy its image here ({e.strerror or type(e).__name__})", dst) from None
        label = type(label)(**{**label.__dict__, "image": f"images/{src.name}"})
        write_label(out / "labels" / f"{src.stem}.json", label)
        print(f"{f} -> {out / 'labels' / (src.stem + '.json')}")
    return 0


def optimizer_settings(items: list[str]) -> dict:
    """``--set optimizer.KEY=VALUE`` items as ``{KEY: value}`` (values parsed as YAML)."""
    import yaml

    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        section, dot, name = key.strip().rpartition(".")
        if not eq or not name or (dot and section != "optimizer"):
            raise LinknetError(f"--set takes optimizer.KEY=VALUE (only the optimizer's settings can "
                               f"change after training), got {item!r}")
        out[name] = yaml.safe_load(value)
    return out


def _cmd_recognize(args) -> int:
    from tqdm import tqdm

    from linknet.config import save_config
    from linknet.executor import default_workers, make_executor
    from linknet.fileio import check_outputs, ensure_dir
    from linknet.interface.recognize import (
        BatchSettings,
        expand_inputs,
        load_default_model,
        recognize_files,
        with_optimizer,
    )
    from linknet.mechanics.animate import parse_crank
    from linknet.pipeline import load_model

    settings = BatchSettings(seed=args.seed, animate=args.animate, crank=parse_crank(args.crank, "--crank"))
    overrides = optimizer_settings(args.set)
    images = expand_inputs(args.images)
    out = Path(args.out)
    kinds = (".json", ".png") + ((".gif", ".csv") if args.animate else ())
    # two inputs of one name (a/x.png, b/x.png) are refused here: neither overwrites the other
    check_outputs([(out / "config.yaml", None)]
                  + [(out / f"{Path(p).stem}{kind}", p) for p in images for kind in kinds],
                  [*images, *([args.checkpoint] if args.checkpoint else [])])
    ensure_dir(out)
    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.style)
    model = with_optimizer(model, overrides)
    save_config(out / "config.yaml", model.config)
    counts = {"done": 0, "skipped": 0, "failed": 0}
    failures = []
    # several images use every core by default (a pool of forked workers shares the start-up)
    workers = args.workers if args.workers is not None else default_workers(len(images))
    with make_executor(workers, args.scheduler) as executor:
        if len(images) > 1:
            print(f"recognize: {len(images)} images {executor.where} -> {out}")
        # a bar only for several images on a terminal (tqdm's disable=None)
        bar = tqdm(total=len(images), desc="recognize", unit="image", disable=None if len(images) > 1 else True)
        for image in recognize_files(model, images, out, settings, executor, force=args.force):
            counts[image.status] += 1
            bar.update(1)
            bar.set_postfix(counts, refresh=False)
            if image.status == "failed":
                failures.append(image.error)
                tqdm.write(f"linknet: error: {image.error}", file=sys.stderr)
            elif image.status == "done":
                tqdm.write(f"{image.path}: {image.summary} in {image.seconds:.1f} s -> "
                           f"{', '.join(str(f) for f in image.files)}")
                if image.error:
                    tqdm.write(f"linknet: error: {image.error}", file=sys.stderr)
                    failures.append(image.error)
        bar.close()
    # on stdout: stderr holds exactly one line per failed input, for scripts that read it
    if len(images) > 1 or counts["skipped"]:
        print(f"recognize: {counts['done']} done, {counts['skipped']} skipped (outputs already there; --force "
              f"redoes them), {counts['failed']} failed" + "".join(f"\n  {f}" for f in failures if f))
    return 1 if failures else 0


def _cmd_animate(args) -> int:
    from linknet.fileio import check_outputs, ensure_dir
    from linknet.mechanics.animate import animate_file

    if args.out and len(args.files) > 1:
        raise LinknetError(f"--out names one GIF, for one input only ({len(args.files)} given; leave it out "
                           "to write NAME.gif beside each)")
    gifs = [Path(args.out) if args.out else Path(path).with_suffix(".gif") for path in args.files]
    check_outputs([(o, f) for f, gif in zip(args.files, gifs) for o in (gif, gif.with_suffix(".csv"))],
                  [*args.files, *([args.image] if args.image else [])])
    if args.out:  # the default NAME.gif lies beside its JSON, in a folder that exists where the JSON does
        ensure_dir(Path(args.out).parent)
    failed = 0
    for path, out in zip(args.files, gifs):
        try:
            anim = animate_file(path, out, crank=args.crank, rank=args.rank, image=args.image,
                                max_frames=args.frames)
        except LinknetError as e:
            failed += 1
            print(f"linknet: error: {e}", file=sys.stderr)
            continue
        print(f"{path}: {anim.summary} -> {anim.gif_path}, joint paths -> {anim.csv_path}")
    return 1 if failed else 0


def _cmd_export(args) -> int:
    from linknet.candidates import read_recognition
    from linknet.fileio import atomic_write_bytes, check_outputs
    from linknet.mechanics.animate import parse_crank
    from linknet.mechanics.export import to_pylinkage_script

    out = Path(args.out) if args.out else Path(args.file).with_suffix(".pylinkage.py")
    check_outputs([(out, args.file)], [args.file])
    _, _, solutions = read_recognition(args.file)
    if not 1 <= args.rank <= len(solutions):
        raise LinknetError(f"has {len(solutions)} solutions, no rank {args.rank}", args.file)
    script = to_pylinkage_script(solutions[args.rank - 1].linkage, crank=parse_crank(args.crank, args.file),
                                 source=args.file)
    atomic_write_bytes(out, script.encode())
    print(f"wrote {out}")
    return 0


def _cmd_serve(args) -> int:
    import tempfile

    try:
        import uvicorn

        from linknet.interface.web.app import create_app
    except ImportError as e:
        raise LinknetError(f"linknet serve needs the web extra (pip install -e \".[web]\"): {e}") from None
    from linknet.interface.recognize import load_default_model
    from linknet.pipeline import load_model

    model = load_model(args.checkpoint) if args.checkpoint else load_default_model(args.style)
    workdir = Path(args.workdir) if args.workdir else Path(tempfile.gettempdir()) / "linknet-serve"
    app = create_app(model, workdir, max_age_hours=args.max_age_hours)
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"linknet serve: http://{host}:{args.port}/ (work folders in {workdir}; Ctrl-C stops)", flush=True)
    uvicorn.run(app, host=args.host, port=args.port, log_level="warning")
    return 0


def executor_arguments(p: argparse.ArgumentParser, per_core: bool = False) -> None:
    """``--workers`` and ``--scheduler``, shared by ``linknet recognize`` and ``evaluate.py``.

    ``per_core``: the default is one worker per core, at most one per job (``--workers`` None),
    instead of 1 (in this process)."""
    p.add_argument("--workers", type=int, default=None if per_core else 1,
                   help="local worker processes (1: in this process; 0: one per core; default "
                        + ("one per core, at most one per image)" if per_core else "1)"))
    p.add_argument("--scheduler", default=None,
                   help="a Dask scheduler address (tcp://HOST:PORT; default $LINKNET_SCHEDULER), or 'local' "
                        "for a LocalCluster of --workers processes; needs the 'cluster' extra")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="linknet", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    g = sub.add_parser("generate", help="write a synthetic SPEC dataset (textbook or sketch split, or the "
                                        "randomized family)")
    g.add_argument("--split", choices=["textbook", "sketch", "randomized"], required=True)
    g.add_argument("--out", required=True)
    g.add_argument("--count", type=int, default=None,
                   help="number of images (default: the split's size; randomized: required)")
    g.add_argument("--seed", type=int, default=None)
    g.add_argument("--config", default=None, help="a YAML config whose generator/render sections apply")
    g.set_defaults(func=_cmd_generate)

    s = sub.add_parser("show", help="contact sheet PNG of a dataset with its labels drawn over")
    s.add_argument("dataset")
    s.add_argument("--out", required=True)
    s.add_argument("--columns", type=int, default=6)
    s.add_argument("--limit", type=int, default=None)
    s.add_argument("--per-subset", type=int, default=None, help="at most N images of each subset")
    s.set_defaults(func=_cmd_show)

    m = sub.add_parser("import-labelme", help="convert LabelMe annotation files into a SPEC dataset")
    m.add_argument("files", nargs="+")
    m.add_argument("--out", required=True)
    m.set_defaults(func=_cmd_import_labelme)

    r = sub.add_parser("recognize", help="recognize linkages in images (SPEC section 2 JSON + overlay PNG)")
    r.add_argument("images", nargs="+", help="image files (PNG, JPEG, ...; any size, grey, colour or 16-bit), "
                   "folders of them, or quoted glob patterns ('figs/**/*.png')")
    r.add_argument("--out", required=True, help="folder for NAME.json (SPEC section 2) and NAME.png per image, and the config.yaml used")
    r.add_argument("--checkpoint", default=None, help="a model from train.py (default: the shipped one)")
    r.add_argument("--style", choices=STYLES, default=DEFAULT_STYLE,
                   help="which shipped model to use when no checkpoint is given (default: both, "
                        "one model for figures and sketches alike; textbook, sketch: each split's own)")
    r.add_argument("--seed", type=int, default=0, help="the optimizer's seed (same seed, same solutions)")
    r.add_argument("--animate", action="store_true", help="also write NAME.gif and NAME.csv of the motion")
    r.add_argument("--crank", default=None, help="driving crank as 'G,M' (ground pivot, moving joint)")
    r.add_argument("--set", action="append", default=[], metavar="optimizer.KEY=VALUE",
                   help="change an optimizer setting, e.g. --set optimizer.runs=1 (faster, less thorough)")
    executor_arguments(r, per_core=True)
    r.add_argument("--force", action="store_true",
                   help="recognize every image again (default: skip images whose outputs exist and match "
                        "the model, settings and image)")
    r.set_defaults(func=_cmd_recognize)

    a = sub.add_parser("animate", help="animated GIF (and CSV of joint paths) of a recognized mechanism")
    a.add_argument("files", nargs="+", help="NAME.json files written by 'linknet recognize'")
    a.add_argument("--out", default=None, help="GIF path (one input only; default NAME.gif beside it)")
    a.add_argument("--crank", default=None, help="driving crank as 'G,M' (ground pivot, moving joint)")
    a.add_argument("--rank", type=int, default=1, help="which solution to animate (1 = top)")
    a.add_argument("--image", default=None, help="draw over this image instead of the one named in the JSON")
    a.add_argument("--frames", type=int, default=72, help="GIF frames per crank sweep")
    a.set_defaults(func=_cmd_animate)

    x = sub.add_parser("export", help="a recognized solution as a pylinkage script")
    x.add_argument("file", help="NAME.json written by 'linknet recognize'")
    x.add_argument("--out", default=None)
    x.add_argument("--rank", type=int, default=1)
    x.add_argument("--crank", default=None)
    x.set_defaults(func=_cmd_export)

    w = sub.add_parser("serve", help="correct recognitions in the browser and watch them move (pip install -e \".[web]\")")
    w.add_argument("--port", type=int, default=8000)
    w.add_argument("--host", default="127.0.0.1", help="address to bind (default: this machine only)")
    w.add_argument("--checkpoint", default=None, help="a model from train.py (default: the shipped one)")
    w.add_argument("--style", choices=STYLES, default=DEFAULT_STYLE,
                   help="which shipped model to use when no checkpoint is given (default: both)")
    w.add_argument("--workdir", default=None, help="where each upload's folder goes (default: TMP/linknet-serve)")
    w.add_argument("--max-age-hours", type=float, default=12.0, help="remove work folders untouched this long")
    w.set_defaults(func=_cmd_serve)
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
