"""How many clicks it takes in ``linknet serve`` to correct real drawings, against the metric's minimum.

Evaluation only (nothing is tuned on these images). For each image the real page is driven in
headless Chromium (Playwright): the image is uploaded with its label (so the page shows the
minimum correction steps of the recognizer's top answer, ``linknet.evaluation.metrics.
correction_steps``), then a scripted user looks at the top answer the page shows, makes the one
correction it sees first, by clicking or dragging on the drawing exactly as a person would, and
waits for the re-solve, until the page says the answer matches the label and its ground pivots
are the labelled ones (or 12 corrections are spent). The scripted user's order: drag a joint of
the answer that lies off every true place onto a true joint the answer lacks; add a missing joint
(clicking the candidate drawn there, if any, else the spot); connect two joints on one true body
(a connection added is held in every answer, so adds go first); delete a joint of the answer that
is no true joint; remove a connection of the answer that is no true edge; then mark or unmark
ground pivots. Each correction is one click or one drag.

    python bench/study_serve_clicks.py [--style textbook] [--names a,b,...] [--data ../shared/realworld]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's linknet, not an installed one

import numpy as np  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402

from linknet.data.labels import read_label  # noqa: E402
from linknet.evaluation.metrics import match_radius, scoring_truth  # noqa: E402
from linknet.interface.recognize import load_default_model  # noqa: E402
from linknet.interface.web.app import background_server, create_app  # noqa: E402

NAMES = ["pyslvs_crank_rocker", "mechplot_4bar_disc", "rbd_fourbar_notebook", "g2mec_fourbar",
         "mechplot_4bar_demo2", "lmd_fourbar_tablet"]
CHROMIUM = "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]
MAX_CLICKS = 12


def next_correction(state: dict, label) -> dict | None:
    """The first correction the scripted user sees on the top answer, or None when it is right."""
    truth = scoring_truth(label)
    radius = match_radius(label.width, label.height)
    top = state["solutions"][0]
    cj = top["candidate_joints"]
    P = np.asarray(top["joints"], float).reshape(-1, 2)
    T = truth.linkage.joints
    D = np.linalg.norm(P[:, None] - T[None], axis=2) if len(P) else np.zeros((0, len(T)))
    rows, cols = linear_sum_assignment(np.where(D <= radius, D, 1e6)) if len(P) else ([], [])
    match = {int(r): int(c) for r, c in zip(rows, cols) if D[r, c] <= radius}
    free_true = [t for t in range(len(T)) if t not in match.values()]
    free_pred = [p for p in range(len(P)) if p not in match]
    ignore = np.asarray(truth.ignore_xy).reshape(-1, 2)
    # 1. a joint of the answer off every true place and a true joint the answer lacks: drag the
    # one onto the other (the pairs nearest overall; a move keeps the joint's connections)
    if free_true and free_pred:
        r, c = linear_sum_assignment(D[np.ix_(free_pred, free_true)])
        k = int(np.argmin(D[np.ix_(free_pred, free_true)][r, c]))
        return {"kind": "move_joint", "joint": cj[free_pred[r[k]]], "to": T[free_true[c[k]]].tolist()}
    # 2. a missing true joint: click the candidate there, or the spot
    cands = {j["id"]: j for j in state["joints"]}
    for t in free_true:
        near = [j for j in cands.values() if np.hypot(j["x"] - T[t, 0], j["y"] - T[t, 1]) <= radius]
        at = min(near, key=lambda j: np.hypot(j["x"] - T[t, 0], j["y"] - T[t, 1])) if near else None
        return {"kind": "add_joint", "at": [at["x"], at["y"]] if at else T[t].tolist()}
    inv = {t: p for p, t in match.items()}
    required = set(truth.required_edges)
    optional = set(truth.optional_edges)
    # 3. a true edge the answer lacks (first: a connection added is held in every answer)
    have = {tuple(sorted((match[i], match[j]))) for i, j in top["edges"] if i in match and j in match}
    for e in sorted(required - have):
        return {"kind": "add_edge", "i": cj[inv[e[0]]], "j": cj[inv[e[1]]]}
    # 4. a joint of the answer that is no true joint (detections on extra points cost nothing)
    for p in free_pred:
        if not (len(ignore) and np.min(np.linalg.norm(ignore - P[p], axis=1)) <= radius):
            return {"kind": "delete_joint", "joint": cj[p]}
    # 5. a connection of the answer that is no true edge
    for i, j in top["edges"]:
        if i in match and j in match:
            e = tuple(sorted((match[i], match[j])))
            if e not in required and e not in optional:
                return {"kind": "remove_edge", "i": cj[i], "j": cj[j]}
    # 6. ground pivots
    ground = {match[g] for g in top["ground"] if g in match}
    for t in sorted(set(label.ground) - ground):
        return {"kind": "mark_ground", "joint": cj[inv[t]]}
    for t in sorted(ground - set(label.ground)):
        return {"kind": "unmark_ground", "joint": cj[inv[t]]}
    return None


def _idle(page) -> dict:
    page.wait_for_function("() => window.linknet.state() !== null && !window.linknet.busy()", timeout=120_000)
    return page.evaluate("() => window.linknet.state()")


def _screen(page, x, y):
    return page.evaluate("([x, y]) => window.linknet.toScreen(x, y)", [x, y])


def perform(page, step: dict, state: dict) -> None:
    """One correction, by clicking or dragging on the page."""
    joints = {j["id"]: j for j in state["joints"]}
    kind = step["kind"]
    mode = {"move_joint": "move", "add_joint": "add", "delete_joint": "delete", "remove_edge": "delete",
            "add_edge": "connect", "mark_ground": "ground", "unmark_ground": "ground"}[kind]
    page.click(f"button[data-mode={mode}]")
    if kind in ("delete_joint", "mark_ground", "unmark_ground"):
        j = joints[step["joint"]]
        s = _screen(page, j["x"], j["y"])
        page.mouse.click(s["x"], s["y"])
    elif kind == "add_joint":
        s = _screen(page, *step["at"])
        page.mouse.click(s["x"], s["y"])
    elif kind in ("move_joint", "add_edge"):
        a = joints[step["joint"] if kind == "move_joint" else step["i"]]
        b = step["to"] if kind == "move_joint" else [joints[step["j"]]["x"], joints[step["j"]]["y"]]
        s, e = _screen(page, a["x"], a["y"]), _screen(page, *b)
        page.mouse.move(s["x"], s["y"])
        page.mouse.down()
        page.mouse.move((s["x"] + e["x"]) / 2, (s["y"] + e["y"]) / 2, steps=4)
        page.mouse.move(e["x"], e["y"], steps=4)
        page.mouse.up()
    elif kind == "remove_edge":
        a, b = joints[step["i"]], joints[step["j"]]
        s = _screen(page, 0.6 * a["x"] + 0.4 * b["x"], 0.6 * a["y"] + 0.4 * b["y"])
        page.mouse.click(s["x"], s["y"])


def study(page, image: Path, label_path: Path) -> dict:
    label = read_label(label_path)
    page.goto(page.url.split("#")[0])
    page.set_input_files("#file", [str(image), str(label_path)])
    state = _idle(page)
    row = {"name": image.stem, "min_steps": state["min_steps"], "clicks": 0, "structure_clicks": 0,
           "ground_clicks": 0, "log": []}
    while row["clicks"] < MAX_CLICKS:
        step = next_correction(state, label)
        if step is None:
            break
        perform(page, step, state)
        after = _idle(page)
        if page.evaluate("() => document.querySelector('#message').className") == "error":
            row["log"].append(f"{step['kind']}: refused ({page.inner_text('#message')})")
        else:
            row["log"].append(step["kind"])
        row["clicks"] += 1
        row["ground_clicks" if "ground" in step["kind"] else "structure_clicks"] += 1
        state = after
    row["reached_truth"] = bool(state["correct"]) and next_correction(state, label) is None
    row["correct_structure"] = bool(state["correct"])
    row["resolve_ms_last"] = state["resolve_ms"]
    return row


def main(argv=None) -> list[dict]:
    from playwright.sync_api import sync_playwright

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--style", default="textbook", choices=["textbook", "sketch"])
    p.add_argument("--names", default=",".join(NAMES))
    p.add_argument("--data", default=str(ROOT.parent / "shared" / "realworld"))
    args = p.parse_args(argv)
    data = Path(args.data)
    rows = []
    with tempfile.TemporaryDirectory(prefix="study-serve-") as tmp:
        app = create_app(load_default_model(args.style), Path(tmp) / "work")
        with background_server(app) as url, sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(url + "/")
            for name in args.names.split(","):
                image = next(p for p in (data / "images").glob(f"{name}.*"))
                row = study(page, image, data / "labels" / f"{name}.json")
                rows.append(row)
                print(f"{name}: minimum {row['min_steps']}, clicks {row['clicks']} "
                      f"({row['structure_clicks']} joints/connections + {row['ground_clicks']} ground), "
                      f"truth reached: {row['reached_truth']}; {', '.join(row['log'])}", flush=True)
            browser.close()
    print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    main()
