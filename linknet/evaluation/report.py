"""Reports of an evaluation: a Markdown report beside the paper's published numbers, PNG bar
charts (Figures 17/20) and PR-curve PNGs (Figures 15/16, 18/19), and TensorBoard logs.

Everything here reads the results dict of :mod:`linknet.evaluation.protocol` (and, for the PR curves,
its per-image records); nothing is recomputed beyond pooling the records into curves.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from linknet.candidates import read_recognition
from linknet.evaluation.metrics import average_precision, pr_curve
from linknet.evaluation.protocol import (
    BODY_JOINT_LABELS,
    BODY_LABELS,
    CONDITIONS,
    JOINT_LABELS,
    LEARNED_JOINT_LABELS,
    TOP_N,
    _pool,
)
from linknet.fileio import atomic_write_bytes, load_rgb
from linknet.vision.joints import joint_variants
from linknet.vision.learned import FUSED_VARIANT, NET_VARIANT
from linknet.viz import draw_candidates, draw_linkage, side_by_side

# The paper's published numbers (Eicholtz & Kara, Tables 3, 4, 6, 7; mAP rows and per subset).
PAPER_JOINT_AP = {
    "textbook": {"Ginsberg": (0.48, 0.79, 0.75, 0.88), "McGillKing": (0.89, 0.88, 0.96, 0.95),
                 "MeriamKraige": (0.91, 0.91, 0.92, 0.93), "mAP": (0.76, 0.86, 0.88, 0.92)},
    "sketch": {"user08": (0.61, 0.59, 0.81, 0.82), "user09": (0.93, 0.94, 0.97, 0.97),
               "user10": (0.65, 0.73, 0.75, 0.83), "mAP": (0.73, 0.75, 0.84, 0.87)},
}
#: Columns: SVM4 (SVM+FG, CSVM+FG), SVM2 (...), |d_g| (...), |t_g| (...).
PAPER_BODY_AP = {
    "textbook": {"Ginsberg": (0.84, 0.78, 0.59, 0.85, 0.34, 0.49, 0.06, 0.10),
                 "McGillKing": (0.49, 0.52, 0.32, 0.39, 0.16, 0.19, 0.06, 0.08),
                 "MeriamKraige": (0.48, 0.53, 0.25, 0.34, 0.11, 0.18, 0.04, 0.06),
                 "mAP": (0.60, 0.61, 0.38, 0.53, 0.20, 0.29, 0.05, 0.08)},
    "sketch": {"user08": (0.47, 0.46, 0.26, 0.28, 0.15, 0.17, 0.26, 0.27),
               "user09": (0.41, 0.47, 0.26, 0.32, 0.16, 0.23, 0.30, 0.41),
               "user10": (0.65, 0.66, 0.15, 0.23, 0.07, 0.15, 0.11, 0.15),
               "mAP": (0.51, 0.53, 0.22, 0.28, 0.13, 0.18, 0.22, 0.28)},
}
BODY_COLUMNS = tuple(f"{jm} {bm}" for bm in BODY_LABELS for jm in BODY_JOINT_LABELS + LEARNED_JOINT_LABELS)
#: The line of a body method's curve by its joints: solid with SVM+FG, dashed with the context
#: classifiers (CSVM+FG), dash-dotted fused with the pin network, dotted the network alone.
LINE_STYLES = {**{v.label: "--" if v.use_context else "-" for v in joint_variants()},
               FUSED_VARIANT.label: "-.", NET_VARIANT.label: ":"}
PAPER_BODY_COLUMNS = tuple(f"{jm} {bm}" for bm in BODY_LABELS[:4] for jm in BODY_JOINT_LABELS)  # the paper's four
#: Figures 17 and 20 are bar charts; the paper's text states these of their values.
PAPER_OPTIMIZATION = {
    "textbook": {
        "all": {"solvable": "> 0.90"},
        1: {"top1_solved": "0.993"},
        5: {"top1": "0.702", "user_effort_ratio": "0.097", "solved": "highest"},
        "note": "every condition reduces user effort by at least 75 % (ratio < 0.25)",
    },
    "sketch": {
        "all": {"solvable": "0.967"},
        5: {"solved": "0.40", "top5_solved": "1.00", "user_effort_ratio": "0.27-0.28"},
        6: {"top5_solved": "1.00", "user_effort_ratio": "0.27-0.28"},
        1: {"user_effort_ratio": "0.27-0.28"}, 2: {"user_effort_ratio": "0.27-0.28"},
    },
}
OPT_COLUMNS = ("solvable", "solved") + tuple(f"top{n}" for n in TOP_N) + ("top1_solvable",) + tuple(
    f"top{n}_solved" for n in TOP_N) + ("merged_top1_solvable", "merged_top5_solvable", "user_effort_ratio")


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    def line(cells):
        # a pipe inside a cell (|d_g|) would end the cell
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return [line(header), "|" + "---|" * len(header)] + [line(r) for r in rows]


def _radius_line(results: dict) -> str:
    r = results["match_radius"]
    return (f"Matching radius: {r['fraction_of_diagonal'] * 100:g} % of the image diagonal "
            f"({r['pixels_at_800x600']:g} px at 800 x 600).")


def split_markdown(results: dict) -> str:
    """The Markdown report of :func:`linknet.evaluation.protocol.evaluate_split` results."""
    split = results["split"]
    subsets = results["subsets"]
    table_j, table_b = ("3", "4") if split == "textbook" else ("6", "7")
    figure = "17" if split == "textbook" else "20"
    lines = [f"# linknet evaluation: {split} split", "",
             f"{results['images']} test images in subsets {', '.join(subsets)}; conditions "
             f"{', '.join(map(str, results['conditions']))} of Table 5 (9 to 14 are ours: 9 and 10 CSVM+FG joints "
             "with SVM6 and SVM7 bodies; 11 and 12 the exact search over calibrated evidence with the "
             "detectors of 5 and 10; 13 and 14 the same search and SVM7 bodies with learned joints, the pin "
             "network fused with the CSVM and alone). SVM6 and SVM7 are ours too: SVM6 is SVM4's features plus whether the "
             "pair's cheapest path passes a third joint, and that joint's confidence; SVM7 adds the "
             "mean ink along the pair's straight segment and learns on the quadratic map of the "
             "seven features. " + _radius_line(results), "",
             "Each test subset is held out: its detectors are trained on every other subset only "
             "(section 6.2). The paper's subsets are other images (private datasets), so only "
             "the mAP rows and the trends are comparable.", ""]
    ja = results["joint_ap"]
    methods = list(ja)  # Table 1's, then the learned ones where scored
    lines += [f"## Joint detection AP (Table {table_j})", ""]
    if len(methods) > len(JOINT_LABELS):
        lines += ["Ours beside Table 1's: NET+FG, the pin network alone (trained on the randomized family "
                  "only); FUSED+FG, the pin network fused with the CSVM (the fusion fitted on the training "
                  "subsets), as the shipped models detect.", ""]
    rows = [[s] + [_fmt(ja[m]["per_subset"].get(s)) for m in methods] for s in subsets]
    rows.append(["**mAP**"] + [f"**{_fmt(ja[m]['map'])}**" for m in methods])
    paper = dict(zip(JOINT_LABELS, PAPER_JOINT_AP[split]["mAP"]))
    rows.append(["paper mAP"] + [f"{paper[m]:.2f}" if m in paper else "-" for m in methods])
    lines += _table(["subset"] + methods, rows) + [""]
    lines += ["Paper, per subset:", ""]
    lines += _table(["subset"] + list(JOINT_LABELS),
                    [[s] + [f"{v:.2f}" for v in vals] for s, vals in PAPER_JOINT_AP[split].items()]) + [""]
    ba = results["body_ap"]
    cols = [c for c in BODY_COLUMNS if c in ba]
    lines += [f"## Body detection AP (Table {table_b})", ""]
    rows = [[s] + [_fmt(ba[c]["per_subset"].get(s)) for c in cols] for s in subsets]
    rows.append(["**mAP**"] + [f"**{_fmt(ba[c]['map'])}**" for c in cols])
    paper = dict(zip(PAPER_BODY_COLUMNS, PAPER_BODY_AP[split]["mAP"]))
    rows.append(["paper mAP"] + [f"{paper[c]:.2f}" if c in paper else "-" for c in cols])
    lines += _table(["subset"] + cols, rows) + [""]
    lines += ["Paper, per subset:", ""]
    lines += _table(["subset"] + list(PAPER_BODY_COLUMNS),
                    [[s] + [f"{v:.2f}" for v in vals] for s, vals in PAPER_BODY_AP[split].items()]) + [""]
    lines += [f"## Optimization (Figure {figure})", "",
              "Fractions pooled over the test images (top-N over the optimization runs; "
              "`_solved`: over the runs of solved images); the user effort ratio is the mean "
              "over images (+- one standard deviation) of the top solution's correction steps "
              "over the truth's joints plus edges. Paper values in brackets where its text "
              "states them (the figure itself is a bar chart).", ""]
    paper_opt = PAPER_OPTIMIZATION[split]
    rows = []
    for cid in results["conditions"]:
        o = results["optimization"][str(cid)]
        cells = [str(cid), CONDITIONS[cid].name]
        for k in OPT_COLUMNS:
            v = _fmt(o.get(k))
            if k == "user_effort_ratio" and o.get(k) is not None:
                v += f" +- {o['user_effort_ratio_std']:.2f}"
            p = paper_opt.get(cid, {}).get(k) or paper_opt.get("all", {}).get(k)
            cells.append(f"{v} ({p})" if p else v)
        rows.append(cells)
    lines += _table(["ID", "condition"] + list(OPT_COLUMNS), rows) + [""]
    if "note" in paper_opt:
        lines += [f"Paper: {paper_opt['note']}.", ""]
    lines += ["Per subset:", ""]
    rows = []
    for cid in results["conditions"]:
        for s, o in results["optimization"][str(cid)]["per_subset"].items():
            rows.append([str(cid), s, str(o["images"])] + [_fmt(o.get(k)) for k in OPT_COLUMNS])
    lines += _table(["ID", "subset", "images"] + list(OPT_COLUMNS), rows) + [""]
    calibrated = {str(cid): results["optimization"][str(cid)].get("calibration") for cid in results["conditions"]}
    lines += _calibration_block({f"condition {c}": v for c, v in calibrated.items() if v})
    lines += _charts_block(results)
    return "\n".join(lines) + "\n"


def _calibration_block(calibrations: dict) -> list[str]:
    """The expected calibration error of the candidates' probabilities, where they have them."""
    if not calibrations:
        return []
    lines = ["## Calibration of the candidates' probabilities", "",
             "Expected calibration error (10 equal bins) of the calibrated probability of every scored "
             "candidate joint and edge that reached the structure search, against the truth; the "
             "Platt maps were fitted on out-of-fold detections of the training images only.", ""]
    rows = [[name, _fmt(c["joints"]["ece"]), str(c["joints"]["samples"]), _fmt(c["edges"]["ece"]),
             str(c["edges"]["samples"])] for name, c in calibrations.items()]
    lines += _table(["", "joint ECE", "joints", "edge ECE", "edges"], rows) + ["", "![reliability](reliability.png)", ""]
    return lines


def dataset_markdown(results: dict, title: str) -> str:
    """The Markdown report of :func:`linknet.evaluation.protocol.evaluate_dataset` results."""
    lines = [f"# linknet evaluation: {title}", "", f"{results['images']} images. " + _radius_line(results), "",
             "No training: the given model recognizes every image. Fractions pooled over the images.", ""]
    rows = [[k, _fmt(results.get(k))] for k in ("joint_ap", "body_ap", "solvable", "solved", "top1", "top5",
                                                 "top1_solvable", "top1_solved", "top5_solved",
                                                 "merged_top1", "merged_top1_solvable", "merged_top5_solvable",
                                                 "user_effort_ratio")]
    lines += _table(["metric", "value"], rows) + [""]
    lines += ["Per image:", ""]
    rows = []
    for name, r in results["per_image"].items():
        rows.append([name, _fmt(r["joint_ap"]), "yes" if r["solvable"] else "no", "yes" if r["solved"] else "no",
                     str(r["merged_rank"] or "-"), str(r["steps"]), _fmt(r["user_effort_ratio"])])
    lines += _table(["image", "joint AP", "solvable", "solved", "rank", "steps", "effort"], rows) + [""]
    lines += ["![PR curves](pr_curves.png)", ""]
    if results.get("calibration"):
        lines += _calibration_block({"all images": results["calibration"]})
    return "\n".join(lines) + "\n"


def _charts_block(results: dict) -> list[str]:
    return ["## Charts", "", "![optimization](optimization.png)", "",
            "![joint PR curves](pr_joints.png)", "", "![body PR curves](pr_bodies.png)", ""]


# --------------------------------------------------------------------------- PNG charts


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend, imported on first use: it costs a second
    of start-up that the evaluation's library users (and report-less runs) need not pay."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save_figure(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    _pyplot().close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def optimization_chart(results: dict, path: Path) -> Path:
    """Bar chart of Figure 17/20: each metric per condition, error bars on the effort ratio."""
    plt = _pyplot()

    conds = results["conditions"]
    fig, ax = plt.subplots(figsize=(11, 4))
    width = 0.8 / max(len(conds), 1)
    x = np.arange(len(OPT_COLUMNS))
    for k, cid in enumerate(conds):
        o = results["optimization"][str(cid)]
        values = [o.get(m) if o.get(m) is not None else 0.0 for m in OPT_COLUMNS]
        err = [0.0] * (len(OPT_COLUMNS) - 1) + [o.get("user_effort_ratio_std", 0.0)]
        ax.bar(x + k * width, values, width, yerr=err, capsize=2, label=f"{cid}: {CONDITIONS[cid].name}")
    ax.set_xticks(x + width * (len(conds) - 1) / 2, OPT_COLUMNS, rotation=20)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction")
    ax.set_title(f"Optimization results ({results.get('split', '')})")
    ax.legend(fontsize=7, ncol=2)
    return _save_figure(fig, path)


def reliability_chart(calibrations: dict, path: Path) -> Path:
    """Reliability diagrams ``{name: calibration summary}``: fraction true against mean predicted
    probability per bin, joints and edges side by side, the diagonal for reference."""
    return _save_figure(_reliability_figure(calibrations), path)


def reliability_image(calibration: dict) -> np.ndarray:
    """The reliability diagrams of one calibration summary as an ``(H, W, 3)`` uint8 image."""
    buf = io.BytesIO()
    fig = _reliability_figure({"validation": calibration})
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    _pyplot().close(fig)
    return np.asarray(Image.open(buf).convert("RGB"))


def _reliability_figure(calibrations: dict):
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    for ax, kind in zip(axes, ("joints", "edges")):
        ax.plot([0, 1], [0, 1], color="0.7", lw=1, ls="--")
        for name, c in calibrations.items():
            p = np.asarray([np.nan if v is None else v for v in c[kind]["mean_probability"]], np.float64)
            f = np.asarray([np.nan if v is None else v for v in c[kind]["fraction_true"]], np.float64)
            ok = np.isfinite(p) & np.isfinite(f)
            ax.plot(p[ok], f[ok], marker="o", label=f"{name} (ECE {c[kind]['ece']:.3f})")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("predicted probability")
        ax.set_ylabel("fraction true")
        ax.set_title(f"candidate {kind}")
        ax.legend(fontsize=7)
    return fig


def pr_chart(curves: dict[str, tuple[np.ndarray, np.ndarray, float | None]], title: str, path: Path) -> Path:
    """PR curves ``{name: (precision, recall, ap)}`` in one PNG.

    As the paper's Figures 16 and 19: a body method's curves share a colour, their line says the
    joints (:data:`LINE_STYLES`).
    """
    plt = _pyplot()

    many = len(curves) > 10  # the legend beside the axes, not over the curves
    fig, ax = plt.subplots(figsize=(9.0 if many else 5.5, 4.5))
    methods = list(dict.fromkeys(name.split(" ", 1)[-1] for name in curves))
    colours = plt.get_cmap("tab10").colors
    for name, (p, r, ap) in curves.items():
        joints = name.split(" ", 1)[0]
        style = LINE_STYLES.get(joints, "-") if " " in name else "-"
        colour = colours[methods.index(name.split(" ", 1)[-1]) % len(colours)]
        ax.plot(r, p, style, color=colour, label=f"{name} (AP {_fmt(ap)})")
    ax.set_xlim(0, 1.0)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_title(title)
    if many:
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0), ncol=2 if len(curves) > 16 else 1)
        fig.tight_layout()
    else:
        ax.legend(fontsize=7)
    return _save_figure(fig, path)


def split_curves(records: list[dict], kind: str) -> dict[str, tuple]:
    """Pooled PR curves of every method in split records (``kind``: "joints" or "bodies")."""
    columns = JOINT_LABELS + LEARNED_JOINT_LABELS if kind == "joints" else BODY_COLUMNS
    names = [c for c in columns if records and all(c in r[kind] for r in records)]
    out = {}
    for name in names:
        conf, tp, n = _pool([r[kind][name] for r in records])
        p, rc, _ = pr_curve(conf, tp, n)
        out[name] = (p, rc, average_precision(conf, tp, n) if n else None)
    return out


def write_split_report(results: dict, records: list[dict], out: str | Path) -> Path:
    """report.md, optimization.png, pr_joints.png, pr_bodies.png under ``out``."""
    out = Path(out)
    optimization_chart(results, out / "optimization.png")
    pr_chart(split_curves(records, "joints"), f"Joint detection ({results['split']})", out / "pr_joints.png")
    pr_chart(split_curves(records, "bodies"), f"Body detection ({results['split']})", out / "pr_bodies.png")
    calibrated = {f"condition {c}": results["optimization"][str(c)]["calibration"] for c in results["conditions"]
                  if results["optimization"][str(c)].get("calibration")}
    if calibrated:
        reliability_chart(calibrated, out / "reliability.png")
    return atomic_write_bytes(out / "report.md", split_markdown(results).encode())


def write_dataset_report(results: dict, records: list[dict], out: str | Path, title: str) -> Path:
    """report.md and pr_curves.png under ``out`` for a dataset evaluation."""
    out = Path(out)
    curves = {}
    for kind in ("joints", "bodies"):
        conf, tp, n = _pool([r[kind] for r in records])
        p, rc, _ = pr_curve(conf, tp, n)
        curves[kind] = (p, rc, average_precision(conf, tp, n) if n else None)
    pr_chart(curves, title, out / "pr_curves.png")
    if results.get("calibration"):
        reliability_chart({"all images": results["calibration"]}, out / "reliability.png")
    return atomic_write_bytes(out / "report.md", dataset_markdown(results, title).encode())


# --------------------------------------------------------------------------- TensorBoard


def add_pr_curve(writer, tag: str, record_list: list[dict], step: int = 0) -> None:
    """Exact PR curve of pooled records via ``add_pr_curve_raw`` (false negatives included).

    ``add_pr_curve`` would only see the detections, so its recall would ignore the true objects
    that were never detected; the raw form takes our counts at every distinct threshold.
    """
    conf, tp, n = _pool(record_list)
    if n == 0 or len(conf) == 0:
        return
    p, r, _ = pr_curve(conf, tp, n)
    ctp = np.round(r * n).astype(np.int64)
    positives = np.arange(1, len(conf) + 1)
    order = np.sort(-conf)
    # number of detections at or above each distinct threshold
    last = np.r_[order[1:] != order[:-1], True]
    counted = positives[last]
    cfp = counted - ctp
    fn = n - ctp
    tn = np.zeros_like(ctp)
    # TensorBoard expects thresholds increasing: reverse (least confident first).
    writer.add_pr_curve_raw(tag, ctp[::-1], cfp[::-1], tn, fn[::-1], p[::-1], r[::-1], step,
                            num_thresholds=len(ctp))


def write_tensorboard(logdir: str | Path, results: dict, records: list[dict], images: list | None = None,
                      step: int = 0) -> None:
    """PR curves per method and subset, AP and optimization scalars, and example images.

    Args:
        logdir: TensorBoard log folder.
        results: evaluation results (split or dataset).
        records: the per-image records they came from.
        images: optional ``(tag, HWC uint8 array)`` pairs (detections and top solutions).
    """
    # imported here: tensorboard takes seconds to import, and only this writer needs it
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(logdir))
    try:
        split = "joint_ap" in results and isinstance(results["joint_ap"], dict)
        if split:
            for kind, names in (("joints", list(results["joint_ap"])), ("bodies", list(results["body_ap"]))):
                for name in names:
                    add_pr_curve(writer, f"pr_{kind}/{name}/all", [r[kind][name] for r in records], step)
                    for s in results["subsets"]:
                        add_pr_curve(writer, f"pr_{kind}/{name}/{s}",
                                     [r[kind][name] for r in records if r["subset"] == s], step)
            for name, v in results["joint_ap"].items():
                if v["map"] is not None:
                    writer.add_scalar(f"joint_map/{name}", v["map"], step)
            for name, v in results["body_ap"].items():
                if v["map"] is not None:
                    writer.add_scalar(f"body_map/{name}", v["map"], step)
            for cid, o in results["optimization"].items():
                for k in OPT_COLUMNS:
                    if o.get(k) is not None:
                        writer.add_scalar(f"optimization/{k}/condition_{cid}", o[k], step)
        else:
            for kind in ("joints", "bodies"):
                add_pr_curve(writer, f"pr_{kind}/all", [r[kind] for r in records], step)
            for k in ("joint_ap", "body_ap", "solvable", "solved", "top1", "top5", "user_effort_ratio"):
                if results.get(k) is not None:
                    writer.add_scalar(f"metrics/{k}", results[k], step)
        for tag, picture in images or []:
            writer.add_image(tag, np.asarray(picture), step, dataformats="HWC")
    finally:
        writer.close()


def example_images(samples: list, predictions_dir: str | Path, count: int = 3) -> list[tuple[str, np.ndarray]]:
    """Detections and the top solution of the first ``count`` samples (as Figure 14)."""
    out = []
    for s in samples[:count]:
        path = Path(predictions_dir) / f"{s.name}.json"
        if not path.is_file():
            continue
        _, cands, sols = read_recognition(path)
        rgb = load_rgb(s.image_path)
        panels = [rgb, draw_candidates(rgb, cands)]
        if sols:
            panels.append(draw_linkage(rgb, sols[0].linkage))
        out.append((f"examples/{s.name}", side_by_side(*panels)))
    return out

