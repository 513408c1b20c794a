// linknet serve: the page. Plain JavaScript, no library, nothing fetched but this server's API.
"use strict";
(function () {
  const NS = "http://www.w3.org/2000/svg";
  const PALETTE = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4", "#42d4f4", "#f032e6", "#9a6324", "#469990", "#800000"];
  const $ = (id) => document.getElementById(id);
  let S = null;          // the session's view, as the API returns it
  let rank = 1;          // which answer is shown
  let mode = "add";
  let busy = false;
  let drag = null;       // {joint, x0, y0} while a pointer is down on a joint
  let anim = null;       // the running animation timer
  let motion = null;

  // ------------------------------------------------------------------ the API
  async function api(method, url, body, raw) {
    const opts = { method };
    if (body instanceof FormData) opts.body = body;
    else if (body !== undefined) { opts.body = JSON.stringify(body); opts.headers = { "Content-Type": "application/json" }; }
    let res;
    try { res = await fetch(url, opts); } catch (e) { throw new Error("the server does not answer (" + e.message + ")"); }
    const type = res.headers.get("content-type") || "";
    if (!res.ok) {
      let msg = res.status + " " + res.statusText;
      if (type.includes("json")) { const j = await res.json(); if (j.error) msg = j.error; }
      throw new Error(msg);
    }
    return type.includes("json") && !raw ? res.json() : res.blob();
  }

  function say(text, error) {
    const m = $("message");
    m.textContent = text || "";
    m.className = error ? "error" : "";
  }

  async function run(label, job) {
    if (busy) return;
    busy = true;
    document.body.style.cursor = "progress";
    say(label + " ...");
    try { await job(); }
    catch (e) { say(e.message, true); }
    finally { busy = false; document.body.style.cursor = ""; }
  }

  // ------------------------------------------------------------------ upload
  function upload(files) {
    if (!files || !files.length) return;
    const form = new FormData();
    for (const f of files) form.append("files", f, f.name);
    run("recognizing " + Array.from(files).map((f) => f.name).join(", "), async () => {
      const view = await api("POST", "/api/sessions", form);
      stop();
      S = view; rank = 1; motion = null;
      $("crank").innerHTML = '<option value="">auto</option>';
      render();
      say("recognized " + S.name + ": " + S.joints.length + " joint candidates, " + S.edges.length + " connections");
    });
  }
  $("file").addEventListener("change", (e) => { upload(e.target.files); e.target.value = ""; });
  document.addEventListener("dragover", (e) => { e.preventDefault(); document.body.classList.add("dragging"); });
  document.addEventListener("dragleave", () => document.body.classList.remove("dragging"));
  document.addEventListener("drop", (e) => { e.preventDefault(); document.body.classList.remove("dragging"); upload(e.dataTransfer.files); });

  // ------------------------------------------------------------------ drawing
  function el(name, attrs, parent) {
    const e = document.createElementNS(NS, name);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function clear(id) { const g = $(id); while (g.firstChild) g.removeChild(g.firstChild); return g; }
  function radius() { return Math.max(4, Math.hypot(S.width, S.height) / 150); }
  function joint(id) { return S.joints.find((j) => j.id === id); }
  function solution() { return S.solutions[rank - 1] || null; }

  function render() {
    const svg = $("view");
    svg.hidden = false; $("drop").hidden = true; $("tools").hidden = false;
    svg.setAttribute("viewBox", `-0.5 -0.5 ${S.width} ${S.height}`);
    svg.style.aspectRatio = `${S.width} / ${S.height}`;
    svg.style.width = Math.min(S.width, 1400) + "px";
    const pic = $("picture");
    pic.setAttribute("width", S.width); pic.setAttribute("height", S.height);
    if (S.has_image) pic.setAttribute("href", `/api/sessions/${S.id}/image`); else pic.removeAttribute("href");
    if (rank > S.solutions.length) rank = Math.max(1, S.solutions.length);
    const r = radius();
    const cg = clear("candidates");
    for (const e of S.edges) {
      const a = joint(e.i), b = joint(e.j);
      el("line", { x1: a.x, y1: a.y, x2: b.x, y2: b.y, class: "cand-edge" + (e.user ? " user" : "") }, cg);
    }
    for (const j of S.joints) el("circle", { cx: j.x, cy: j.y, r: r, class: "cand-joint" + (j.user || j.moved || j.kept ? " user" : "") }, cg);
    const sg = clear("solution");
    const sol = solution();
    if (sol) {
      sol.bodies.forEach((body, b) => {
        for (let p = 0; p < body.length; p++) for (let q = p + 1; q < body.length; q++) {
          const a = sol.joints[body[p]], c = sol.joints[body[q]];
          el("line", { x1: a[0], y1: a[1], x2: c[0], y2: c[1], class: "sol-edge", stroke: PALETTE[b % PALETTE.length] }, sg);
        }
      });
      sol.joints.forEach((p, k) => {
        const ground = sol.ground.includes(k);
        el(ground ? "rect" : "circle", ground ? { x: p[0] - r, y: p[1] - r, width: 2 * r, height: 2 * r, class: "sol-joint ground" }
          : { cx: p[0], cy: p[1], r: r, class: "sol-joint" }, sg);
      });
    }
    // hit targets: every connection, then every joint on top
    for (const e of S.edges) {
      const a = joint(e.i), b = joint(e.j);
      el("line", { x1: a.x, y1: a.y, x2: b.x, y2: b.y, class: "hit-edge", "data-i": e.i, "data-j": e.j }, sg);
    }
    for (const j of S.joints) el("circle", { cx: j.x, cy: j.y, r: 1.8 * r, class: "hit", "data-joint": j.id }, sg);
    // answers
    const ranks = clear("ranks");
    ranks.append("Answer ");
    S.solutions.forEach((s, k) => {
      const btn = document.createElement("button");
      btn.textContent = String(k + 1);
      btn.dataset.rank = String(k + 1);
      btn.title = s.feasible ? "a 1-DOF mechanism" : "no valid mechanism: the likely connections alone";
      btn.className = k + 1 === rank ? "on" : "";
      btn.onclick = () => { rank = k + 1; stop(); motion = null; render(); };
      ranks.appendChild(btn);
    });
    if (!S.solutions.length) ranks.append("none (add joints and connections)");
    $("undo").disabled = !S.can_undo;
    for (const b of document.querySelectorAll("[data-mode]")) b.className = b.dataset.mode === mode ? "on" : "";
    $("counter").textContent = `Corrections: ${S.steps}`;
    let min = "";
    if (S.min_steps !== null) {
      min = `minimum for the recognizer's answer: ${S.min_steps}; still needed now: ${S.remaining_steps}`;
      if (S.correct) min += " - matches the label";
    }
    $("minimum").textContent = min;
    $("timing").textContent = S.resolve_ms !== null && S.resolve_ms !== undefined ? `(re-solved in ${S.resolve_ms} ms)` : "";
    const t = $("motion-text");
    if (sol && !sol.feasible) { t.textContent = "this answer is no valid mechanism (nothing among the candidates meets the constraints)"; t.className = "infeasible"; }
    else if (!motion) { t.textContent = ""; t.className = ""; }
  }

  // ------------------------------------------------------------------ pointer corrections
  function point(evt) {
    const svg = $("view");
    const p = svg.createSVGPoint();
    p.x = evt.clientX; p.y = evt.clientY;
    const q = p.matrixTransform(svg.getScreenCTM().inverse());
    return { x: q.x, y: q.y };
  }
  function nearestJoint(pt) {
    let best = null, dist = 2.2 * radius();
    for (const j of S.joints) { const d = Math.hypot(j.x - pt.x, j.y - pt.y); if (d < dist) { best = j; dist = d; } }
    return best;
  }
  function correct(body) {
    return run("re-solving", async () => {
      stop();
      S = await api("POST", `/api/sessions/${S.id}/corrections`, body);
      motion = null;
      render();
      say(body.kind === "undo" ? "undone" : body.kind.replace("_", " ") + ": done");
    });
  }
  const svg = $("view");
  svg.addEventListener("pointerdown", (evt) => {
    if (!S || busy) return;
    const pt = point(evt);
    const t = evt.target;
    drag = { x0: pt.x, y0: pt.y, joint: t.dataset && t.dataset.joint !== undefined ? Number(t.dataset.joint) : null,
             edge: t.dataset && t.dataset.i !== undefined ? [Number(t.dataset.i), Number(t.dataset.j)] : null };
    svg.setPointerCapture(evt.pointerId);
    evt.preventDefault();
  });
  svg.addEventListener("pointermove", (evt) => {
    if (!drag || drag.joint === null || (mode !== "move" && mode !== "connect")) return;
    const pt = point(evt), j = joint(drag.joint), line = $("rubber");
    line.style.display = "";
    for (const [k, v] of Object.entries({ x1: j.x, y1: j.y, x2: pt.x, y2: pt.y })) line.setAttribute(k, v);
  });
  svg.addEventListener("pointerup", (evt) => {
    if (!drag) return;
    const d = drag; drag = null;
    $("rubber").style.display = "none";
    const pt = point(evt);
    const moved = Math.hypot(pt.x - d.x0, pt.y - d.y0) > 2;
    if (mode === "add") {
      const j = d.joint !== null ? joint(d.joint) : null;
      correct(j ? { kind: "add_joint", x: j.x, y: j.y } : { kind: "add_joint", x: pt.x, y: pt.y });
    } else if (mode === "delete") {
      if (d.joint !== null) correct({ kind: "delete_joint", joint: d.joint });
      else if (d.edge) correct({ kind: "remove_edge", i: d.edge[0], j: d.edge[1] });
      else say("click a joint or a connection to delete it", true);
    } else if (mode === "move") {
      if (d.joint !== null && moved) correct({ kind: "move_joint", joint: d.joint, x: pt.x, y: pt.y });
      else say("drag a joint to where it belongs", true);
    } else if (mode === "connect") {
      const target = nearestJoint(pt);
      if (d.joint !== null && target && target.id !== d.joint) correct({ kind: "add_edge", i: d.joint, j: target.id });
      else say("drag from one joint to another to connect them", true);
    } else if (mode === "ground") {
      if (d.joint === null) { say("click a joint to mark or unmark it as a ground pivot", true); return; }
      const sol = solution();
      const k = sol ? sol.candidate_joints.indexOf(d.joint) : -1;
      const isGround = k >= 0 && sol.ground.includes(k);
      correct({ kind: isGround ? "unmark_ground" : "mark_ground", joint: d.joint });
    }
  });
  for (const b of document.querySelectorAll("[data-mode]")) b.addEventListener("click", () => { mode = b.dataset.mode; if (S) render(); });
  $("undo").addEventListener("click", () => S && correct({ kind: "undo" }));
  document.addEventListener("keydown", (e) => {
    if (!S || e.target.tagName === "SELECT" || e.ctrlKey || e.metaKey) return;
    const m = { a: "add", d: "delete", m: "move", c: "connect", g: "ground" }[e.key.toLowerCase()];
    if (m) { mode = m; render(); }
    if (e.key.toLowerCase() === "z") correct({ kind: "undo" });
  });

  // ------------------------------------------------------------------ play
  function stop() {
    if (anim) clearInterval(anim);
    anim = null;
    clear("anim"); clear("paths");
    $("solution").style.opacity = "";
    $("play").textContent = "Play";
  }
  $("play").addEventListener("click", () => {
    if (!S) return;
    if (anim) { stop(); return; }
    run("simulating", async () => {
      const crank = $("crank").value;
      motion = await api("GET", `/api/sessions/${S.id}/motion?rank=${rank}` + (crank ? `&crank=${crank}` : ""));
      const sel = $("crank");
      sel.innerHTML = '<option value="">auto</option>' + motion.cranks.map((c) => `<option value="${c[0]},${c[1]}">${c[0]}-${c[1]}</option>`).join("");
      sel.value = crank;
      const t = $("motion-text");
      t.textContent = motion.message; t.className = motion.moving ? "" : "infeasible";
      say(motion.moving ? "playing" : "not animated: " + motion.message, !motion.moving);
      if (!motion.moving) return;
      const pg = clear("paths");
      motion.paths.forEach((path, j) => {
        if (motion.ground.includes(j)) return;
        el("polyline", { points: path.map((p) => p.join(",")).join(" ") + (motion.full_rotation ? " " + path[0].join(",") : ""), class: "path" }, pg);
      });
      $("solution").style.opacity = "0.25";
      $("play").textContent = "Stop";
      let f = 0;
      const r = radius();
      const draw = () => {
        const g = clear("anim"), pose = motion.frames[f % motion.frames.length];
        for (const [i, j] of motion.edges) el("line", { x1: pose[i][0], y1: pose[i][1], x2: pose[j][0], y2: pose[j][1], class: "anim-edge" }, g);
        pose.forEach((p, k) => el(motion.ground.includes(k) ? "rect" : "circle", motion.ground.includes(k)
          ? { x: p[0] - r, y: p[1] - r, width: 2 * r, height: 2 * r, class: "anim-joint" } : { cx: p[0], cy: p[1], r: r, class: "anim-joint" }, g));
        f++;
      };
      draw();
      anim = setInterval(draw, 50);
    });
  });

  // ------------------------------------------------------------------ exports
  for (const a of document.querySelectorAll("#exports a")) {
    a.addEventListener("click", () => {
      if (!S) return;
      run("exporting " + a.textContent, async () => {
        const crank = $("crank").value;
        const url = `/api/sessions/${S.id}/export/${a.dataset.kind}?rank=${rank}` + (crank ? `&crank=${crank}` : "");
        const blob = await api("GET", url, undefined, true);
        const names = { json: ".json", csv: ".csv", gif: ".gif", py: ".pylinkage.py", png: ".png", label: ".label.json" };
        const link = document.createElement("a");
        link.href = URL.createObjectURL(blob);
        link.download = S.name + names[a.dataset.kind];
        document.body.appendChild(link); link.click(); link.remove();
        setTimeout(() => URL.revokeObjectURL(link.href), 10000);
        say("exported " + link.download);
      });
    });
  }

  // for tests and scripts: the state and image-to-screen coordinates
  window.linknet = {
    state: () => S, rank: () => rank, busy: () => busy,
    toScreen(x, y) {
      const svg = $("view"), p = svg.createSVGPoint();
      p.x = x; p.y = y;
      const q = p.matrixTransform(svg.getScreenCTM());
      return { x: q.x, y: q.y };
    },
  };
})();
