"""A load check of ``linknet serve``: 8 users at once uploading and correcting, against a real server.

The server is ``python -m linknet serve`` in a subprocess (the shipped textbook model unless
``--style`` or ``--checkpoint`` say otherwise, a fresh work folder); each simulated user is a
thread with its own ``httpx`` client. A user uploads a bundled example (users alternate between
``linknet/examples/sketch.png`` and ``fourbar.png``), then makes the corrections of Figure 13 on
its top answer, each answered by a re-solve: delete a joint, add it back where it was, remove a
connection, add it back, move a joint by 4 px, mark and unmark a ground pivot, undo. Reported: the
errors (any non-2xx answer, or an answer without solutions), the median and 90th percentile of a
correction's round trip and of the server's own re-solve time (``resolve_ms``), per image and over
all, and the uploads' times. The last line is one JSON object.

    python bench/bench_serve.py [--users 8] [--style textbook] [--rounds 1]
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's linknet, not an installed one

import httpx  # noqa: E402

IMAGES = [ROOT / "linknet" / "examples" / "sketch.png", ROOT / "linknet" / "examples" / "fourbar.png"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(workdir: Path, style: str, checkpoint: str | None) -> tuple[subprocess.Popen, str]:
    port = free_port()
    cmd = [sys.executable, "-m", "linknet", "serve", "--port", str(port), "--workdir", str(workdir), "--style", style]
    if checkpoint:
        cmd += ["--checkpoint", checkpoint]
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**__import__("os").environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server stopped: {proc.stdout.read()}")
        try:
            if httpx.get(url + "/", timeout=2).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the server did not start in 120 s")


def corrections(view: dict) -> list[dict]:
    """The scripted corrections of one user, on its first top answer (session joint ids)."""
    top = view["solutions"][0]
    cj = top["candidate_joints"]
    joints = {j["id"]: j for j in view["joints"]}
    a = cj[0]
    i, j = top["edges"][0]
    edge = sorted((cj[i], cj[j]))
    moving = next((cj[k] for k in range(len(cj)) if k not in top["ground"]), cj[-1])
    return [{"kind": "delete_joint", "joint": a},
            {"kind": "add_joint", "x": joints[a]["x"], "y": joints[a]["y"]},
            {"kind": "remove_edge", "i": edge[0], "j": edge[1]},
            {"kind": "add_edge", "i": edge[0], "j": edge[1]},
            {"kind": "move_joint", "joint": moving, "x": joints[moving]["x"] + 4, "y": joints[moving]["y"]},
            {"kind": "mark_ground", "joint": moving},
            {"kind": "unmark_ground", "joint": moving},
            {"kind": "undo"}]


def user(url: str, image: Path, rounds: int, out: dict, errors: list) -> None:
    with httpx.Client(base_url=url, timeout=120) as client:
        t0 = time.perf_counter()
        r = client.post("/api/sessions", files=[("files", (image.name, image.read_bytes(), "image/png"))])
        out["upload"] = time.perf_counter() - t0
        if r.status_code != 200:
            errors.append(f"upload {image.name}: {r.status_code} {r.text[:100]}")
            return
        view = r.json()
        sid = view["id"]
        for _ in range(rounds):
            for body in corrections(view):
                t0 = time.perf_counter()
                r = client.post(f"/api/sessions/{sid}/corrections", json=body)
                dt = time.perf_counter() - t0
                if r.status_code != 200 or not r.json()["solutions"]:
                    errors.append(f"{image.name} {body['kind']}: {r.status_code} {r.text[:100]}")
                    continue
                if body["kind"] != "undo":
                    out.setdefault("round_trip", []).append(dt)
                    out.setdefault("resolve", []).append(r.json()["resolve_ms"] / 1000)


def _stats(values: list[float]) -> dict:
    if not values:
        return {}
    q = statistics.quantiles(values, n=10)[-1] if len(values) > 1 else values[0]
    return {"median_ms": round(1000 * statistics.median(values), 1), "p90_ms": round(1000 * q, 1), "n": len(values)}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--users", type=int, default=8)
    p.add_argument("--rounds", type=int, default=1, help="times each user repeats its corrections")
    p.add_argument("--style", default="textbook", choices=["textbook", "sketch"])
    p.add_argument("--checkpoint", default=None)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-serve-") as tmp:
        proc, url = start_server(Path(tmp), args.style, args.checkpoint)
        try:
            results = [{} for _ in range(args.users)]
            errors: list[str] = []
            images = [IMAGES[k % len(IMAGES)] for k in range(args.users)]
            threads = [threading.Thread(target=user, args=(url, im, args.rounds, res, errors))
                       for im, res in zip(images, results)]
            t0 = time.perf_counter()
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            wall = time.perf_counter() - t0
        finally:
            proc.terminate()
            proc.wait(30)
    report = {"users": args.users, "style": args.style, "errors": len(errors), "error_lines": errors[:10],
              "wall_seconds": round(wall, 1),
              "upload": _stats([r["upload"] for r in results if "upload" in r]),
              "correction_round_trip": _stats([v for r in results for v in r.get("round_trip", [])]),
              "resolve": _stats([v for r in results for v in r.get("resolve", [])])}
    for image in IMAGES:
        mine = [r for r, im in zip(results, images) if im == image]
        report[image.name] = {"correction_round_trip": _stats([v for r in mine for v in r.get("round_trip", [])]),
                              "resolve": _stats([v for r in mine for v in r.get("resolve", [])])}
    for line in errors[:10]:
        print(line)
    print(json.dumps(report))
    return report


if __name__ == "__main__":
    main()
