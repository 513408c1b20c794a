"""One user's work in ``linknet serve``: an upload, its candidates, the corrections, the answers.

Where it sits: behind the web API (:mod:`linknet.interface.web.app`), beside the command line. An
upload (an image, or a saved ``NAME.json`` of ``linknet recognize``, with an optional SPEC
section 1 label) is recognized once by :func:`linknet.pipeline.recognize_image`; its candidates
are kept in the session. A correction (Figure 13's steps: add, delete or move a joint, add or
remove a connection, and marking a ground pivot) edits the candidates and the corrections held
fixed, and only the structure search reruns (:func:`linknet.pipeline.resolve`); an added or moved
joint also gets g2's score of its pairs (:func:`linknet.pipeline.score_joint_pairs`). Motion,
exports and the minimum correction steps are the command line's own functions
(:mod:`linknet.mechanics.animate`, :mod:`linknet.mechanics.export`,
:func:`linknet.evaluation.metrics.correction_steps`).

Every file of a session lies in its own folder, named by an unguessable id
(:func:`secrets.token_urlsafe`), under one work directory: the upload, ``state.json`` (written
atomically after every change, so a restarted server picks the session up again) and the
exports. :class:`SessionStore` removes folders untouched for longer than ``max_age_hours``.
"""

from __future__ import annotations

import copy
import hashlib
import io
import re
import secrets
import shutil
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from PIL import Image

from linknet.candidates import Candidates, Solution, read_recognition, recognition_json
from linknet.data.labels import Label, parse_label, write_label
from linknet.errors import LinknetError
from linknet.evaluation.metrics import correction_steps, match_radius, scoring_truth, solution_correct
from linknet.fileio import atomic_write_bytes, atomic_write_json, ensure_dir, read_json, save_image
from linknet.mechanics.linkage import Linkage
from linknet.structure.exact import Held

#: Largest upload accepted, in bytes and in pixels (the recognizer itself reads up to 100 Mpx).
MAX_UPLOAD_BYTES = 25 * 2**20
MAX_UPLOAD_PIXELS = 40_000_000
#: Work folders untouched this long are removed.
MAX_AGE_HOURS = 12.0
#: The calibrated probability given to a joint or connection a user adds (held in anyway).
USER_PROBABILITY = 0.95
#: Longer side of the picture the page shows (the coordinates stay the input's pixels).
VIEW_SIDE = 1600
#: How many answers the page flips through.
TOP = 5
CORRECTIONS = ("add_joint", "delete_joint", "move_joint", "add_edge", "remove_edge", "mark_ground",
               "unmark_ground")
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
_ID = re.compile(r"^[A-Za-z0-9_-]{16,64}$")


class SessionNotFound(LinknetError):
    """No session of that id (never made, or cleaned up)."""


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def bundled_labels() -> dict[str, Path]:
    """sha256 of each bundled example image -> its SPEC label file."""
    out = {}
    for label in sorted((EXAMPLES / "labels").glob("*.json")):
        for image in EXAMPLES.glob(f"{label.stem}.*"):
            if image.suffix.lower() != ".json":
                out[_sha(image.read_bytes())] = label
    return out


class Session:
    """The state of one upload; every method holds the session's lock (one change at a time).

    ``state`` (what ``state.json`` holds): ``name``, ``width``, ``height``, ``image_file`` (the
    upload, or None for a JSON without its image), ``joints`` (``x, y, confidence, probability,
    user, moved, kept, deleted``), ``edges`` (``i, j`` session joint ids, ``confidence,
    probability, user, deleted, frame``: ``frame`` read dashed, taken only as the frame), ``ground`` (joint id -> marked or unmarked), ``steps`` (the
    corrections taken), ``history`` (snapshots for undo), ``truth`` (a SPEC label or None),
    ``min_steps`` (the metric's minimum for the first top answer), ``solutions`` (the current
    answers, ``candidate_joints`` in session joint ids).
    """

    def __init__(self, folder: Path, state: dict, model):
        self.folder, self.state, self.model = folder, state, model
        self.lock = threading.RLock()
        self._prepared = None

    @property
    def id(self) -> str:
        return self.folder.name

    # ------------------------------------------------------------------ making one

    @classmethod
    def create(cls, folder: Path, files: list[tuple[str, bytes]], model, seed: int = 0) -> "Session":
        """A session from uploaded ``(filename, bytes)``: one image and/or one recognition JSON,
        optionally one label JSON. Raises a one-line :class:`LinknetError` for anything else."""
        from linknet.pipeline import prepare_image, recognize_image

        image, recognition, label = None, None, None
        for name, data in files:
            name = Path(name or "upload").name or "upload"
            if len(data) > MAX_UPLOAD_BYTES:
                raise LinknetError(f"is {len(data) / 2**20:.1f} MB, over the limit of "
                                   f"{MAX_UPLOAD_BYTES // 2**20} MB", name)
            if not data:
                raise LinknetError("is empty", name)
            if name.lower().endswith(".json") or data.lstrip()[:1] in (b"{", b"["):
                parsed = _json(name, data)
                if isinstance(parsed, dict) and "candidates" in parsed and "solutions" in parsed:
                    if recognition is not None:
                        raise LinknetError("a second recognition file; upload one at a time", name)
                    recognition = (name, data)
                elif isinstance(parsed, dict) and "joints" in parsed and "edges" in parsed:
                    label = (name, parse_label(parsed, name))
                else:
                    raise LinknetError("is not a linknet result (needs 'candidates' and 'solutions') "
                                       "nor a SPEC label (needs 'joints' and 'edges')", name)
            else:
                if image is not None:
                    raise LinknetError("a second image; upload one image at a time", name)
                image = (name, data)
        if image is None and recognition is None:
            raise LinknetError("no image and no recognition file in the upload")
        ensure_dir(folder)
        state: dict = {"created": time.time(), "steps": [], "history": [], "ground": {}, "truth": None,
                       "min_steps": None, "image_file": None, "seed": int(seed)}
        prepared = None
        if image is not None:
            name, data = image
            suffix = Path(name).suffix.lower()[:8] if re.fullmatch(r"\.[A-Za-z0-9]{1,7}", Path(name).suffix) else ""
            path = folder / f"upload{suffix}"
            atomic_write_bytes(path, data)
            _check_pixels(data, name)
            prepared = _prepare(prepare_image, path, name)
            state.update(name=_stem(name), image_file=path.name, width=prepared.width,
                         height=prepared.height, image_sha=_sha(data))
            save_image(folder / "view.png", _view(prepared.rgb))
        if recognition is not None:
            name, data = recognition
            path = folder / "upload.json"
            atomic_write_bytes(path, data)
            try:
                raw, cands, solutions = read_recognition(path)
                width, height = int(raw["width"]), int(raw["height"])
            except LinknetError as e:
                raise LinknetError(str(e).replace(str(path), name)) from None
            except (KeyError, TypeError, ValueError):
                raise LinknetError("is not a linknet result (needs integer 'width' and 'height')", name) from None
            if prepared is not None and (width, height) != (prepared.width, prepared.height):
                raise LinknetError(f"is for a {width} x {height} image, the image is "
                                   f"{prepared.width} x {prepared.height}", name)
            if prepared is None:
                state.update(name=_stem(name), width=width, height=height)
            _set_candidates(state, cands)
            if prepared is not None and model is not None:  # the drawing's ground evidence at its joints
                from linknet.pipeline import ground_probabilities

                ground = ground_probabilities(model, prepared, cands.joints)
                for joint, p in zip(state["joints"], ground if ground is not None else ()):
                    joint["ground_p"] = float(p)
            state["solutions"] = [_session_solution(s, rank, cands) for rank, s in enumerate(solutions[:TOP], 1)]
        else:
            rec = recognize_image(model, prepared, seed=seed)
            _set_candidates(state, rec.candidates)
            state["solutions"] = [_session_solution(s, rank, rec.candidates)
                                  for rank, s in enumerate(rec.solutions[:TOP], 1)]
        if label is None and state.get("image_sha"):
            known = bundled_labels().get(state["image_sha"])
            if known is not None:
                label = (known.name, parse_label(read_json(known), known.name))
        if label is not None:
            name, lab = label
            if (lab.width, lab.height) != (state["width"], state["height"]):
                raise LinknetError(f"is a label of a {lab.width} x {lab.height} image, the upload is "
                                   f"{state['width']} x {state['height']}", name)
            state["truth"] = lab.to_json()
        session = cls(folder, state, model)
        session._prepared = prepared
        with session.lock:
            if state["truth"] is not None and state["solutions"]:
                state["min_steps"] = session._steps_to_truth(state["solutions"][0])
            session._save()
        return session

    @classmethod
    def load(cls, folder: Path, model) -> "Session":
        try:
            state = read_json(folder / "state.json")
        except LinknetError:
            raise SessionNotFound("no such session (it may have been cleaned up; upload again)") from None
        return cls(folder, state, model)

    # ------------------------------------------------------------------ the view

    def view(self, message: str | None = None) -> dict:
        """What the page draws: candidates, answers, the step counter and, with a label, the
        minimum steps and the steps still needed."""
        with self.lock:
            s = self.state
            top = s["solutions"][0] if s["solutions"] else None
            truth = s["truth"] is not None and top is not None
            return {
                "id": self.id, "name": s["name"], "width": s["width"], "height": s["height"],
                "has_image": s["image_file"] is not None,
                "joints": [{"id": k, "x": j["x"], "y": j["y"], "p": j["probability"], "user": j["user"],
                            "moved": j["moved"], "kept": j["kept"]}
                           for k, j in enumerate(s["joints"]) if not j["deleted"]],
                "edges": [{"i": e["i"], "j": e["j"], "p": e["probability"], "user": e["user"]}
                          for e in s["edges"] if not e["deleted"] and not s["joints"][e["i"]]["deleted"]
                          and not s["joints"][e["j"]]["deleted"]],
                "ground_marks": s["ground"],
                "solutions": s["solutions"],
                "steps": len(s["steps"]), "step_log": [st["kind"] for st in s["steps"]],
                "can_undo": bool(s["history"]),
                "min_steps": s["min_steps"],
                "remaining_steps": self._steps_to_truth(top) if truth else None,
                "correct": self._correct(top) if truth else None,
                "resolve_ms": s.get("resolve_ms"),
                "message": message,
            }

    # ------------------------------------------------------------------ corrections

    def correct(self, kind: str, joint=None, x=None, y=None, i=None, j=None) -> dict:
        """Apply one correction (:data:`CORRECTIONS`, or ``undo``), re-solve, and return the view.

        Raises:
            LinknetError: an unknown kind, a joint or connection that does not exist, a point
                outside the image; the state is unchanged then.
        """
        with self.lock:
            if kind == "undo":
                return self._undo()
            if kind not in CORRECTIONS:
                raise LinknetError(f"unknown correction {kind!r} (one of {', '.join(CORRECTIONS)}, undo)")
            before = self._snapshot()
            try:
                step = getattr(self, f"_{kind}")(joint=joint, x=x, y=y, i=i, j=j)
            except BaseException:
                self._restore(before)
                raise
            self.state["history"].append(before)
            self.state["steps"].append(step)
            self._resolve()
            self._save()
            return self.view()

    def _joint(self, joint, alive: bool = True) -> int:
        js = self.state["joints"]
        try:
            k = int(joint)
        except (TypeError, ValueError):
            raise LinknetError(f"a correction needs a joint id, got {joint!r}") from None
        if not 0 <= k < len(js) or (alive and js[k]["deleted"]):
            raise LinknetError(f"no joint {k} in this session")
        return k

    def _point(self, x, y) -> tuple[float, float]:
        try:
            x, y = float(x), float(y)
        except (TypeError, ValueError):
            raise LinknetError(f"a point needs numbers x and y, got {x!r}, {y!r}") from None
        w, h = self.state["width"], self.state["height"]
        if not (-0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
            raise LinknetError(f"({x:.1f}, {y:.1f}) lies outside the {w} x {h} image")
        return x, y

    def _snap_radius(self) -> float:
        # half the matching radius: a click this near a candidate means that candidate
        return 0.5 * match_radius(self.state["width"], self.state["height"])

    def _add_joint(self, x, y, **_) -> dict:
        x, y = self._point(x, y)
        js = self.state["joints"]
        used = set(self.state["solutions"][0]["candidate_joints"]) if self.state["solutions"] else set()
        near = sorted(((float(np.hypot(j["x"] - x, j["y"] - y)), k) for k, j in enumerate(js)))
        for d, k in near:
            if d > self._snap_radius():
                break
            if not js[k]["deleted"] and k in used:
                raise LinknetError(f"joint {k} of the answer is here already (move or delete it)")
            # a candidate the answer left out, or one deleted before: the user means it
            js[k].update(deleted=False, kept=True)
            return {"kind": "add_joint", "joint": k, "x": x, "y": y, "candidate": True}
        conf = max([j["confidence"] for j in js], default=1.0)
        prob = USER_PROBABILITY if self._calibrated() else None
        js.append({"x": x, "y": y, "confidence": conf, "probability": prob, "user": True, "moved": False,
                   "kept": True, "deleted": False, "ground_p": self._ground_p(x, y)})
        self._score_pairs(len(js) - 1)
        return {"kind": "add_joint", "joint": len(js) - 1, "x": x, "y": y, "candidate": False}

    def _delete_joint(self, joint, **_) -> dict:
        k = self._joint(joint)
        self.state["joints"][k].update(deleted=True, kept=False, moved=False)
        self.state["ground"].pop(str(k), None)
        return {"kind": "delete_joint", "joint": k}

    def _move_joint(self, joint, x, y, **_) -> dict:
        k = self._joint(joint)
        x, y = self._point(x, y)
        self.state["joints"][k].update(x=x, y=y, moved=True, ground_p=self._ground_p(x, y))
        self._score_pairs(k)
        return {"kind": "move_joint", "joint": k, "x": x, "y": y}

    def _pair(self, i, j) -> tuple[int, int]:
        a, b = self._joint(i), self._joint(j)
        if a == b:
            raise LinknetError(f"a connection needs two different joints, got {a} twice")
        return min(a, b), max(a, b)

    def _edge_record(self, a: int, b: int):
        return next((e for e in self.state["edges"] if (e["i"], e["j"]) == (a, b)), None)

    def _add_edge(self, i, j, **_) -> dict:
        a, b = self._pair(i, j)
        e = self._edge_record(a, b)
        if e is None:
            conf = max([e["confidence"] for e in self.state["edges"]], default=1.0)
            e = {"i": a, "j": b, "confidence": conf, "probability": USER_PROBABILITY if self._calibrated() else None}
            self.state["edges"].append(e)
        e.update(user=True, deleted=False)
        return {"kind": "add_edge", "i": a, "j": b}

    def _remove_edge(self, i, j, **_) -> dict:
        a, b = self._pair(i, j)
        e = self._edge_record(a, b)
        if e is None or e["deleted"]:
            raise LinknetError(f"no connection between joints {a} and {b}")
        e.update(user=False, deleted=True)
        return {"kind": "remove_edge", "i": a, "j": b}

    def _mark_ground(self, joint, **_) -> dict:
        k = self._joint(joint)
        self.state["ground"][str(k)] = True
        return {"kind": "mark_ground", "joint": k}

    def _unmark_ground(self, joint, **_) -> dict:
        k = self._joint(joint)
        self.state["ground"][str(k)] = False
        return {"kind": "unmark_ground", "joint": k}

    def _undo(self) -> dict:
        if not self.state["history"]:
            raise LinknetError("nothing to undo")
        self._restore(self.state["history"].pop())
        self.state["steps"].pop()
        self._save()
        return self.view()

    def _snapshot(self) -> dict:
        s = self.state
        return copy.deepcopy({k: s[k] for k in ("joints", "edges", "ground", "solutions")}
                             | {"resolve_ms": s.get("resolve_ms")})

    def _restore(self, snap: dict) -> None:
        self.state.update(copy.deepcopy(snap))

    def _ground_p(self, x: float, y: float) -> float | None:
        """The drawing's ground evidence at a joint placed at ``(x, y)`` (input pixels), as the
        recognizer reads it (:func:`linknet.pipeline.ground_probabilities`), or None."""
        prepared = self.prepared()
        if prepared is None or self.model is None:
            return None
        from linknet.pipeline import ground_probabilities

        p = ground_probabilities(self.model, prepared, [[x, y]])
        return None if p is None else float(p[0])

    def _calibrated(self) -> bool:
        return all(j["probability"] is not None for j in self.state["joints"])

    def _score_pairs(self, k: int) -> None:
        """g2's positive pairs of joint ``k`` become candidate connections (not those a user
        removed, nor those already there)."""
        prepared = self.prepared()
        if prepared is None or self.model is None:
            return
        js = self.state["joints"]
        alive = [n for n, j in enumerate(js) if not j["deleted"]]
        xy = np.array([[js[n]["x"], js[n]["y"]] for n in alive])
        conf = np.array([js[n]["confidence"] for n in alive])
        from linknet.pipeline import score_joint_pairs

        others, pconf, prob = score_joint_pairs(self.model, prepared, xy, conf, alive.index(k))
        calibrated = self._calibrated()
        for m, (o, c) in enumerate(zip(others, pconf)):
            a, b = sorted((k, alive[int(o)]))
            if self._edge_record(a, b) is None:
                p = float(prob[m]) if prob is not None and calibrated else None
                self.state["edges"].append({"i": a, "j": b, "confidence": float(c), "probability": p,
                                            "user": False, "deleted": False})

    # ------------------------------------------------------------------ the search

    def candidates(self) -> tuple[Candidates, list[int], Held]:
        """The corrected candidates (deleted joints and connections left out), the session id
        of each candidate joint, and the corrections the search holds fixed."""
        s = self.state
        js = s["joints"]
        alive = [k for k, j in enumerate(js) if not j["deleted"]]
        index = {k: n for n, k in enumerate(alive)}
        edges = sorted((e for e in s["edges"] if not e["deleted"] and e["i"] in index and e["j"] in index),
                       key=lambda e: (index[e["i"]], index[e["j"]]))
        calibrated = self._calibrated() and all(e["probability"] is not None for e in edges)
        cands = Candidates([[js[k]["x"], js[k]["y"]] for k in alive], [js[k]["confidence"] for k in alive],
                           [(index[e["i"]], index[e["j"]]) for e in edges], [e["confidence"] for e in edges],
                           [js[k]["probability"] for k in alive] if calibrated else None,
                           [e["probability"] for e in edges] if calibrated else None,
                           [e.get("frame", False) and not e["user"] for e in edges],
                           ground_probability=_ground_evidence([js[k] for k in alive]))
        if self.model is not None:  # the recognizer's edge evidence (conditional where its config says)
            from linknet.pipeline import with_given_joints

            cands = with_given_joints(cands, self.model.config.optimizer, self.model.calibration)
        held = Held(joints=frozenset(index[k] for k in alive if js[k]["user"] or js[k]["moved"] or js[k]["kept"]),
                    edges=frozenset((index[e["i"]], index[e["j"]]) for e in edges if e["user"]),
                    ground=frozenset(index[int(k)] for k, v in s["ground"].items() if v and int(k) in index),
                    not_ground=frozenset(index[int(k)] for k, v in s["ground"].items() if not v and int(k) in index))
        return cands, alive, held

    def _resolve(self) -> None:
        from linknet.pipeline import resolve

        cands, alive, held = self.candidates()
        index = {k: n for n, k in enumerate(alive)}
        near = {index[k] for s in self.state["solutions"] for k in s["candidate_joints"] if k in index}
        t0 = time.perf_counter()
        if cands.num_joints >= 2 and len(cands.edges):
            result = resolve(self.model.config, cands, held, seed=self.state["seed"], near=near)
            solutions = list(result.solutions[:TOP])
        else:
            solutions = []
        self.state["resolve_ms"] = round(1000 * (time.perf_counter() - t0), 1)
        self.state["solutions"] = [_session_solution(s, rank, cands, alive) for rank, s in enumerate(solutions, 1)]

    # ------------------------------------------------------------------ truth

    def _truth(self):
        lab = parse_label(self.state["truth"], "truth")
        return scoring_truth(lab), match_radius(lab.width, lab.height)

    def _steps_to_truth(self, solution: dict | None) -> int:
        truth, radius = self._truth()
        return correction_steps(_linkage(solution), truth, radius)

    def _correct(self, solution: dict) -> bool:
        truth, radius = self._truth()
        return bool(solution_correct(_linkage(solution), truth, radius))

    # ------------------------------------------------------------------ motion and exports

    def linkage(self, rank: int = 1) -> Linkage:
        sols = self.state["solutions"]
        if not 1 <= int(rank) <= len(sols):
            raise LinknetError(f"there are {len(sols)} answers, no rank {rank}")
        return _linkage(sols[int(rank) - 1])

    def motion(self, rank: int = 1, crank=None, max_frames: int = 72) -> dict:
        """The answer moving, as ``linknet animate`` moves it (the same crank choice), as JSON:
        the frames' joint positions and every pose's (the traced paths), or why it does not move."""
        from linknet.mechanics.animate import check_crank, describe_motion, motion_frames, parse_crank
        from linknet.mechanics.kinematics import crank_candidates, simulate

        with self.lock:
            lk = self.linkage(rank)
        crank = check_crank(lk, parse_crank(crank, "crank") if isinstance(crank, str) else crank)
        motion = simulate(lk, crank=crank, steps=360)
        out = {"rank": int(rank), "moving": motion.moving, "dof": int(motion.dof), "message": describe_motion(motion),
               "cranks": [list(c) for c in crank_candidates(lk)] if lk.ground else [],
               "crank": list(motion.crank) if motion.crank else None, "edges": [list(e) for e in lk.edges],
               "ground": list(lk.ground)}
        if motion.moving:
            idx = motion_frames(motion, max_frames)
            out.update(frames=np.round(motion.positions[idx], 2).tolist(),
                       paths=np.round(motion.positions, 1).transpose(1, 0, 2).tolist(),
                       full_rotation=bool(motion.full_rotation))
        return out

    def export(self, kind: str, rank: int = 1, crank=None) -> Path:
        """Write one export into the session's ``export/`` folder and return its path: ``json``
        (SPEC section 2 of the corrected candidates and answers, answer ``rank`` first), ``png``
        (the overlay), ``gif`` and ``csv`` (``linknet animate``), ``py`` (``linknet export``),
        ``label`` (SPEC section 1, the corrected answer as training data)."""
        from linknet.mechanics.animate import animate_linkage, parse_crank

        with self.lock:
            lk = self.linkage(rank)
            answer = Solution.from_json(self.state["solutions"][int(rank) - 1])  # with its tracers
            name = self.state["name"] or "linkage"
            out = self.folder / "export"
            crank_pair = parse_crank(crank, "crank") if isinstance(crank, str) else crank
            if kind == "json":
                cands, alive, _ = self.candidates()
                index = {k: n for n, k in enumerate(alive)}
                sols = [self._solution(s, index) for s in self.state["solutions"]]
                sols.insert(0, sols.pop(int(rank) - 1))
                data = recognition_json(self._image_name(), self.state["width"], self.state["height"], cands, sols,
                                        corrections=[dict(s) for s in self.state["steps"]])
                return atomic_write_json(out / f"{name}.json", data)
            if kind == "label":
                image = f"images/{self._image_name()}"
                label = Label(image, self.state["width"], self.state["height"], lk, extra_points=answer.extra_points,
                              extra={"source": "linknet serve: a user's corrected answer",
                                     "corrections": len(self.state["steps"])})
                return write_label(out / "labels" / f"{name}.json", label)
            if kind == "py":
                from linknet.mechanics.export import to_pylinkage_script

                script = to_pylinkage_script(lk, crank=crank_pair, source=f"{name}.json")
                return atomic_write_bytes(out / f"{name}.pylinkage.py", script.encode())
            if kind == "png":
                from linknet.interface.recognize import overlay

                cands, _, _ = self.candidates()
                return save_image(out / f"{name}.png", overlay(self.background(), cands, lk,
                                                               extra_points=answer.extra_points))
            if kind in ("gif", "csv"):
                anim = animate_linkage(lk, self.background(), out / f"{name}.gif", crank=crank_pair,
                                       extra_points=answer.extra_points, extra_point_bodies=answer.extra_point_bodies)
                return anim.gif_path if kind == "gif" else anim.csv_path
            raise LinknetError(f"unknown export {kind!r} (json, png, gif, csv, py, label)")

    def _image_name(self) -> str:
        f = self.state["image_file"]
        return self.state["name"] + (Path(f).suffix if f else ".png")

    def _solution(self, s: dict, index: dict) -> Solution:
        sol = Solution.from_json(s)
        return replace(sol, candidate_joints=tuple(index[k] for k in s["candidate_joints"] if k in index))

    def prepared(self):
        """The upload at working scale (re-read from the session folder after a restart)."""
        if self._prepared is None and self.state["image_file"]:
            from linknet.pipeline import prepare_image

            self._prepared = prepare_image(self.folder / self.state["image_file"])
        return self._prepared

    def background(self) -> np.ndarray:
        prepared = self.prepared()
        if prepared is not None:
            return prepared.rgb
        return np.full((self.state["height"], self.state["width"], 3), 255, np.uint8)

    def view_image(self) -> Path | None:
        path = self.folder / "view.png"
        return path if path.is_file() else None

    def _save(self) -> None:
        atomic_write_json(self.folder / "state.json", self.state, indent=None)


# ---------------------------------------------------------------------- helpers


def _stem(name: str) -> str:
    """The upload's name as the stem of the exports: letters, digits, ``._-`` only."""
    return re.sub(r"[^\w.-]", "_", Path(name).stem).strip(".")[:80] or "linkage"


def _json(name: str, data: bytes):
    import json

    try:
        return json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise LinknetError(f"is not valid JSON ({type(e).__name__}: {' '.join(str(e).split())[:80]})", name) from None


def _check_pixels(data: bytes, name: str) -> None:
    try:
        with Image.open(io.BytesIO(data)) as im:
            w, h = im.size
    except Exception:  # PIL raises many kinds; prepare_image gives the one-line reason
        return
    if w * h > MAX_UPLOAD_PIXELS:
        raise LinknetError(f"image is {w} x {h} ({w * h / 1e6:.0f} Mpx), over the limit of "
                           f"{MAX_UPLOAD_PIXELS / 1e6:.0f} Mpx", name)


def _prepare(prepare_image, path: Path, name: str):
    try:
        return prepare_image(path)
    except LinknetError as e:
        raise LinknetError(str(e).replace(str(path), name)) from None


def _view(rgb: np.ndarray) -> np.ndarray:
    h, w = rgb.shape[:2]
    s = min(1.0, VIEW_SIDE / max(h, w))
    if s >= 1.0:
        return rgb
    return np.asarray(Image.fromarray(rgb).resize((max(1, round(w * s)), max(1, round(h * s))),
                                                  Image.Resampling.LANCZOS))


def _ground_evidence(joints: list[dict]) -> np.ndarray | None:
    """The joints' ground probabilities (``ground_p``) where every joint has one and the drawing
    has ground symbols (:func:`linknet.pipeline.drawn_ground`, as the recognizer takes them), else None."""
    from linknet.pipeline import drawn_ground

    values = [j.get("ground_p") for j in joints]
    return None if any(v is None for v in values) else drawn_ground(np.array(values, np.float64))


def _set_candidates(state: dict, cands: Candidates) -> None:
    jp, ep, gp = cands.joint_probability, cands.edge_probability, cands.ground_probability
    state["joints"] = [{"x": float(x), "y": float(y), "confidence": float(c),
                        "probability": None if jp is None else float(jp[k]), "user": False, "moved": False,
                        "kept": False, "deleted": False, "ground_p": None if gp is None else float(gp[k])}
                       for k, ((x, y), c) in enumerate(zip(cands.joints, cands.joint_confidence))]
    frame = cands.edge_frame
    # "frame": drawn dashed, so the re-solve takes it only as the frame, as the recognizer did
    state["edges"] = [{"i": int(i), "j": int(j), "confidence": float(c),
                       "probability": None if ep is None else float(ep[k]), "user": False, "deleted": False,
                       "frame": bool(frame is not None and frame[k])}
                      for k, ((i, j), c) in enumerate(zip(cands.edges, cands.edge_confidence))]


def _session_solution(s: Solution, rank: int, cands: Candidates, alive: list[int] | None = None) -> dict:
    """A solution as the page and the state hold it: SPEC section 2, ``candidate_joints`` in
    session joint ids (a solution read from a file without them: its joints' nearest candidates)."""
    out = s.to_json(rank)
    cj = list(s.candidate_joints)
    if len(cj) != s.linkage.num_joints:
        cj = [int(np.argmin(np.linalg.norm(cands.joints - p, axis=1))) for p in s.linkage.joints]
    out["candidate_joints"] = [int(alive[c]) if alive is not None else int(c) for c in cj]
    return out


def _linkage(solution: dict) -> Linkage:
    return Linkage(np.asarray(solution["joints"], np.float64).reshape(-1, 2),
                   [tuple(e) for e in solution["edges"]], solution["ground"])


class SessionStore:
    """The sessions of one server: made on upload, found by id, cleaned up when old.

    Args:
        workdir: the folder that holds one folder per session (and nothing else).
        model: the :class:`~linknet.pipeline.Model` every session uses.
        max_age_hours: a session folder untouched this long is removed (at start, then at most
            every ``cleanup_every`` seconds, on the next upload).
    """

    def __init__(self, workdir, model, max_age_hours: float = MAX_AGE_HOURS, cleanup_every: float = 600.0):
        self.workdir = ensure_dir(workdir)
        self.model = model
        self.max_age = float(max_age_hours) * 3600.0
        self.cleanup_every = float(cleanup_every)
        self._sessions: dict[str, Session] = {}
        self._lock = threading.Lock()
        self._cleaned = 0.0
        self.cleanup()

    def create(self, files: list[tuple[str, bytes]]) -> Session:
        if time.time() - self._cleaned > self.cleanup_every:
            self.cleanup()
        sid = secrets.token_urlsafe(18)
        folder = self.workdir / sid
        try:
            session = Session.create(folder, files, self.model)
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        with self._lock:
            self._sessions[sid] = session
        return session

    def get(self, sid: str) -> Session:
        if not _ID.fullmatch(sid or ""):
            raise SessionNotFound("no such session")
        with self._lock:
            session = self._sessions.get(sid)
            if session is None:
                folder = self.workdir / sid
                if not folder.is_dir():
                    raise SessionNotFound("no such session (it may have been cleaned up; upload again)")
                session = self._sessions[sid] = Session.load(folder, self.model)
            return session

    def cleanup(self, now: float | None = None) -> list[str]:
        """Remove the session folders untouched for longer than ``max_age``; their ids."""
        now = time.time() if now is None else now
        gone = []
        for folder in self.workdir.iterdir():
            if not folder.is_dir() or not _ID.fullmatch(folder.name):
                continue
            try:
                touched = max(p.stat().st_mtime for p in [folder, *folder.iterdir()])
            except (OSError, ValueError):
                continue
            if now - touched > self.max_age:
                shutil.rmtree(folder, ignore_errors=True)
                with self._lock:
                    self._sessions.pop(folder.name, None)
                gone.append(folder.name)
        self._cleaned = now
        return gone
