// The editor (spacetime edit): the viewer plus handles on the character's points, a timeline
// of keyframes, contact phases and the re-solve window, controls for the duration and the
// objective's terms, and the server's WebSocket. Every change is an edit message; the server
// re-solves and sends the new motion, which replaces the one on screen (docs/design.md, "The
// editor's protocol").

export function runEditor(boot) {
  const cfg = JSON.parse(document.getElementById("editor-config").textContent);
  const ed = {
    gen: 0,
    shown: 0, // the generation of the motion on screen
    state: "connecting",
    scene: null,
    latencies: [], // ms from a drag's release to its motion drawn
    lastEdit: null,
    messages: 0,
    errors: [],
    cancelled: [], // generations whose solve a newer edit stopped
    viewer: null,
  };
  window.spacetime = Object.assign(window.spacetime || {}, { editor: ed, ready: false });
  const status = document.getElementById("status");
  const errorBox = document.getElementById("error");
  let ws;
  let pendingRelease = null; // {gen?, t0}: a drag released, waiting for its motion

  function say(text, kind) {
    status.textContent = text;
    status.dataset.kind = kind || "";
  }
  function showError(text) {
    errorBox.textContent = text || "";
    errorBox.style.display = text ? "block" : "none";
  }

  function send(msg) {
    if (ws && ws.readyState === 1) ws.send(JSON.stringify(msg));
  }
  ed.send = send;
  ed.edit = (edit) => {
    ed.lastEdit = edit;
    showError("");
    send({ type: "edit", edit });
  };

  function connect() {
    ws = new WebSocket(cfg.ws);
    ws.onopen = () => say("connected: waiting for the first solve", "solving");
    ws.onclose = () => {
      ed.state = "disconnected";
      say("disconnected from the server (spacetime edit stopped?)", "error");
    };
    ws.onmessage = (ev) => {
      ed.messages++;
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      onMessage(msg);
    };
  }

  function onMessage(msg) {
    switch (msg.type) {
      case "scene":
        ed.scene = msg.scene;
        ed.gen = msg.gen;
        ed.canUndo = msg.can_undo;
        ed.canRedo = msg.can_redo;
        ed.window = msg.window;
        if (msg.terms) ed.terms = msg.terms;
        if (pendingRelease && pendingRelease.gen === undefined) pendingRelease.gen = msg.gen;
        if (ui) ui.sceneChanged();
        break;
      case "status":
        if (msg.gen < ed.gen) break;
        ed.state = msg.state;
        if (msg.state === "solving")
          say(
            `solving edit ${msg.gen}` +
              (msg.iteration ? ` · iteration ${msg.iteration}` : "") +
              (msg.objective != null ? ` · J ${msg.objective.toPrecision(6)}` : ""),
            "solving",
          );
        else if (msg.state === "saving") say("saving: the whole pipeline, with its replay check …", "solving");
        break;
      case "motion": {
        if (msg.gen < ed.shown) break; // an older answer arriving late
        ed.shown = msg.gen;
        if (!ed.viewer) {
          ed.viewer = boot(msg.data);
          window.spacetime.editor = ed; // (the viewer's boot made window.spacetime afresh)
          ui = makeUI(ed.viewer);
          ui.sceneChanged();
        } else {
          ed.viewer.setMotion(msg.data);
        }
        ed.motion = msg;
        ui.motionChanged(msg);
        const ok = msg.status === "solved";
        ed.state = ok ? "solved" : msg.status;
        const win = msg.window ? ` in [${msg.window[0].toFixed(2)}, ${msg.window[1].toFixed(2)}] s` : "";
        say(
          (ok ? "solved" : msg.status) +
            ` (edit ${msg.gen}, ${msg.how}${win}, ${msg.solver}, ${msg.iterations} iterations, ${msg.seconds.toFixed(2)} s)` +
            (msg.objective != null ? ` · J ${msg.objective.toPrecision(6)}` : "") +
            (ok ? "" : ` · ${msg.reason || ""}`),
          ok ? "ok" : "error",
        );
        if (pendingRelease && pendingRelease.gen !== undefined && msg.gen >= pendingRelease.gen) {
          // the new motion is drawn on the next animation frame: that is when the user sees it
          const t0 = pendingRelease.t0;
          pendingRelease = null;
          requestAnimationFrame(() => ed.latencies.push(performance.now() - t0));
        }
        window.spacetime.ready = true;
        break;
      }
      case "cancelled":
        ed.cancelled.push(msg.gen);
        break;
      case "error":
        ed.errors.push(msg);
        showError((msg.field ? msg.field + ": " : "") + msg.message);
        if (msg.gen == null || msg.gen >= ed.gen) {
          ed.state = "error";
          if (ed.viewer) say("the edit was refused; the motion on screen is unchanged", "error");
        }
        pendingRelease = null;
        break;
      case "saved":
        ed.saved = msg;
        say(
          `saved ${msg.out} (${msg.status}, ${msg.representation}, ${msg.steps} steps` +
            (msg.replay != null ? `, replays within ${(100 * msg.replay).toFixed(2)} %` : "") +
            ")" +
            (msg.scene_path ? ` and ${msg.scene_path}` : ""),
          msg.status === "solved" ? "ok" : "error",
        );
        break;
    }
  }

  let ui = null;

  // ---------------------------------------------------------------- the editing UI
  function makeUI(v) {
    const { THREE, scene, camera, renderer, controls, size } = v;
    const canvas = renderer.domElement;
    const ray = new THREE.Raycaster();
    const handles = new Map(); // point name → mesh
    const r = 0.02 * size + 0.006;
    const geo = new THREE.SphereGeometry(r, 16, 12);
    const colors = { free: 0x2b6cb0, held: 0xd9480f, drag: 0x2f9e44 };
    let points = null;

    function pointData() {
      const d = v.data().points;
      if (!d) return null;
      const pos = decodeF32(d.position);
      return { names: d.names, pos, planar: d.planar };
    }
    function rebuildHandles() {
      points = pointData();
      if (!points) return;
      for (const n of points.names) {
        if (handles.has(n)) continue;
        const m = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ color: colors.free, depthTest: false }));
        m.renderOrder = 10;
        m.name = n;
        scene.add(m);
        handles.set(n, m);
      }
    }
    function placeHandles(k) {
      if (!points || drag) return;
      const P = points.names.length;
      const held = constrainedPoints(timeOf(k));
      points.names.forEach((n, i) => {
        const o = (k * P + i) * 3;
        const m = handles.get(n);
        m.position.set(points.pos[o], points.pos[o + 1], points.pos[o + 2]);
        m.material.color.setHex(held.has(n) ? colors.held : colors.free);
      });
    }
    v.frameHooks.push(placeHandles);

    function timeOf(k) {
      return v.data().t[k];
    }
    function inContact(name, t) {
      return ((ed.scene && ed.scene.contact) || []).some(
        (c) => c.start - 1e-9 <= t && t <= c.end + 1e-9 && (c.points || []).includes(name),
      );
    }
    function constrainedPoints(t) {
      const out = new Set();
      for (const c of (ed.scene && ed.scene.constraint) || []) {
        if (Math.abs(c.at - t) > 1e-6) continue;
        if (c.point) out.add(c.point);
        if (c.pose != null) for (const n of handles.keys()) out.add(n);
      }
      return out;
    }

    // ---- dragging a handle
    let drag = null;
    const plane = new THREE.Plane();
    const hit = new THREE.Vector3();
    function ndc(e) {
      const b = canvas.getBoundingClientRect();
      return new THREE.Vector2(((e.clientX - b.left) / b.width) * 2 - 1, -((e.clientY - b.top) / b.height) * 2 + 1);
    }
    canvas.addEventListener("pointerdown", (e) => {
      ray.setFromCamera(ndc(e), camera);
      const hits = ray.intersectObjects([...handles.values()], false);
      if (!hits.length) return;
      const m = hits[0].object;
      v.pause();
      controls.enabled = false;
      // a point on the ground then slides on it; any other moves in the view's plane (a planar
      // character's: its own x-z plane)
      const grounded = inContact(m.name, timeOf(v.frame()));
      const normal = grounded
        ? new THREE.Vector3(0, 0, 1)
        : points.planar
          ? new THREE.Vector3(0, 1, 0)
          : camera.getWorldDirection(new THREE.Vector3());
      plane.setFromNormalAndCoplanarPoint(normal, m.position);
      drag = { m, name: m.name, k: v.frame(), start: m.position.clone(), grounded };
      m.material.color.setHex(colors.drag);
      // the edit pins the point at the time on screen: say which (a drag while the motion plays
      // takes whatever time it is at)
      say(`moving ${m.name} at t = ${timeOf(drag.k).toFixed(3)} s: release to solve`);
      canvas.setPointerCapture(e.pointerId);
      e.stopImmediatePropagation(); // the orbit controls do not turn the view under a drag
    }, true);
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) {
        ray.setFromCamera(ndc(e), camera);
        canvas.style.cursor = ray.intersectObjects([...handles.values()], false).length ? "grab" : "";
        return;
      }
      ray.setFromCamera(ndc(e), camera);
      if (ray.ray.intersectPlane(plane, hit)) {
        if (drag.grounded && points.planar) hit.y = drag.start.y;
        drag.m.position.copy(hit);
        v.render();
      }
    });
    const release = (e) => {
      if (!drag) return;
      const d = drag;
      drag = null;
      controls.enabled = true;
      if (d.m.position.distanceTo(d.start) < 1e-9) return; // a click, no move
      const p = d.m.position;
      pendingRelease = { t0: performance.now() };
      ed.edit({ op: "point", time: timeOf(d.k), point: d.name, position: [p.x, p.y, p.z] });
      if (e && e.pointerId !== undefined && canvas.hasPointerCapture(e.pointerId)) canvas.releasePointerCapture(e.pointerId);
    };
    canvas.addEventListener("pointerup", release);
    canvas.addEventListener("pointercancel", release);

    // for scripts and tests: where a handle is on screen, and a drag done by code
    ed.handleScreen = (name) => {
      const m = handles.get(name);
      if (!m) return null;
      const p = m.position.clone().project(camera);
      const b = canvas.getBoundingClientRect();
      return { x: b.left + ((p.x + 1) / 2) * b.width, y: b.top + ((1 - p.y) / 2) * b.height };
    };
    ed.handlePosition = (name) => {
      const m = handles.get(name);
      return m ? [m.position.x, m.position.y, m.position.z] : null;
    };
    ed.drag = (name, position) => {
      pendingRelease = { t0: performance.now() };
      ed.edit({ op: "point", time: timeOf(v.frame()), point: name, position });
    };

    // ---- the timeline
    const tl = document.getElementById("timeline");
    const ROW = { keys: 14, contacts: 34, window: 54 };
    let selected = null; // {kind: "constraint"|"contact", index}
    let tdrag = null;
    const T = () => (ed.scene ? ed.scene.time.duration : v.data().t[v.data().t.length - 1]);
    const PADL = 90;
    function X(t) {
      return PADL + (t / T()) * (tl.clientWidth - PADL - 12);
    }
    function tAt(x) {
      return Math.max(0, Math.min(T(), ((x - PADL) / (tl.clientWidth - PADL - 12)) * T()));
    }
    function snap(t) {
      const N = ed.scene.time.steps;
      return (Math.round((t / T()) * N) * T()) / N;
    }
    function drawTimeline() {
      const dpr = window.devicePixelRatio || 1;
      const w = tl.clientWidth;
      const h = tl.clientHeight;
      if (tl.width !== Math.round(w * dpr)) {
        tl.width = Math.round(w * dpr);
        tl.height = Math.round(h * dpr);
      }
      const g = tl.getContext("2d");
      g.setTransform(dpr, 0, 0, dpr, 0, 0);
      g.clearRect(0, 0, w, h);
      g.font = "11px sans-serif";
      g.fillStyle = "#555";
      g.fillText("keyframes", 4, ROW.keys + 4);
      g.fillText("contacts", 4, ROW.contacts + 4);
      g.fillText("window", 4, ROW.window + 4);
      if (!ed.scene) return;
      // the re-solve window: the one chosen for the last solve, or the user's
      const win = Array.isArray(ed.window) ? ed.window : ed.motion && ed.motion.window;
      g.fillStyle = Array.isArray(ed.window) ? "#74c0fc" : "#d0ebff";
      if (win) g.fillRect(X(win[0]), ROW.window - 6, X(win[1]) - X(win[0]), 12);
      else g.fillRect(X(0), ROW.window - 6, X(T()) - X(0), 12);
      g.fillStyle = "#335";
      g.fillText(Array.isArray(ed.window) ? "set" : ed.window === "whole" ? "whole" : "auto", X(T()) - 30, ROW.window + 4);
      (ed.scene.contact || []).forEach((c0, i) => {
        const sel = selected && selected.kind === "contact" && selected.index === i;
        let c = c0;
        if (tdrag && tdrag.kind === "contact" && tdrag.index === i) {
          if (tdrag.edge) c = { ...c0, [tdrag.edge]: tdrag.t };
          else c = { ...c0, start: c0.start + tdrag.t - tdrag.from, end: c0.end + tdrag.t - tdrag.from };
        }
        g.fillStyle = sel ? "#e8590c" : "#adb5bd";
        g.fillRect(X(c.start), ROW.contacts - 6, Math.max(X(c.end) - X(c.start), 2), 12);
        g.fillStyle = "#222";
        g.fillText((c.points || []).join(" ").slice(0, 40), X(c.start) + 3, ROW.contacts + 4);
      });
      (ed.scene.constraint || []).forEach((c, i) => {
        const sel = selected && selected.kind === "constraint" && selected.index === i;
        const x = X(tdrag && tdrag.kind === "constraint" && tdrag.index === i ? tdrag.t : c.at);
        g.fillStyle = sel ? "#e8590c" : c.pose != null ? "#1864ab" : "#2f9e44";
        g.beginPath();
        g.moveTo(x, ROW.keys - 6);
        g.lineTo(x + 6, ROW.keys);
        g.lineTo(x, ROW.keys + 6);
        g.lineTo(x - 6, ROW.keys);
        g.fill();
      });
      const k = v.frame();
      g.strokeStyle = "#111";
      g.beginPath();
      g.moveTo(X(timeOf(k)), 2);
      g.lineTo(X(timeOf(k)), h - 2);
      g.stroke();
    }
    v.frameHooks.push(drawTimeline);

    function pick(x, y) {
      if (Math.abs(y - ROW.keys) < 9) {
        const cons = ed.scene.constraint || [];
        let best = null;
        cons.forEach((c, i) => {
          const d = Math.abs(X(c.at) - x);
          if (d < 8 && (!best || d < best.d)) best = { kind: "constraint", index: i, d };
        });
        return best;
      }
      if (Math.abs(y - ROW.contacts) < 9) {
        const cs = ed.scene.contact || [];
        for (let i = 0; i < cs.length; i++) {
          const c = cs[i];
          if (Math.abs(X(c.start) - x) < 6) return { kind: "contact", index: i, edge: "start" };
          if (Math.abs(X(c.end) - x) < 6) return { kind: "contact", index: i, edge: "end" };
          if (x > X(c.start) && x < X(c.end)) return { kind: "contact", index: i };
        }
      }
      if (Math.abs(y - ROW.window) < 9) return { kind: "window" };
      return null;
    }
    tl.addEventListener("pointerdown", (e) => {
      const b = tl.getBoundingClientRect();
      const x = e.clientX - b.left;
      const y = e.clientY - b.top;
      const p = pick(x, y);
      selected = p && p.kind !== "window" ? { kind: p.kind, index: p.index } : null;
      if (p && (p.kind === "constraint" || p.kind === "contact")) tdrag = { ...p, t: snap(tAt(x)), from: snap(tAt(x)) };
      else if (p && p.kind === "window") tdrag = { kind: "window", t0: snap(tAt(x)), t: snap(tAt(x)) };
      else {
        v.pause();
        v.setTime(tAt(x));
      }
      tl.setPointerCapture(e.pointerId);
      drawTimeline();
    });
    tl.addEventListener("pointermove", (e) => {
      if (!tdrag) return;
      const b = tl.getBoundingClientRect();
      tdrag.t = snap(tAt(e.clientX - b.left));
      drawTimeline();
    });
    tl.addEventListener("pointerup", () => {
      if (!tdrag) return;
      const d = tdrag;
      tdrag = null;
      if (d.kind === "constraint" && Math.abs(d.t - ed.scene.constraint[d.index].at) > 1e-9)
        ed.edit({ op: "move", index: d.index, time: d.t });
      else if (d.kind === "contact" && d.edge) ed.edit({ op: "contact", index: d.index, [d.edge]: d.t });
      else if (d.kind === "contact" && Math.abs(d.t - d.from) > 1e-9) {
        // the whole phase moved, kept within the motion
        const c = ed.scene.contact[d.index];
        const shift = Math.max(-c.start, Math.min(T() - c.end, d.t - d.from));
        ed.edit({ op: "contact", index: d.index, start: snap(c.start + shift), end: snap(c.end + shift) });
      }
      else if (d.kind === "window" && Math.abs(d.t - d.t0) > 1e-9)
        send({ type: "window", window: [Math.min(d.t0, d.t), Math.max(d.t0, d.t)] });
      drawTimeline();
    });

    // ---- buttons, keys and the controls
    const $ = (id) => document.getElementById(id);
    $("undo").onclick = () => send({ type: "undo" });
    $("redo").onclick = () => send({ type: "redo" });
    $("save").onclick = () => send({ type: "save" });
    $("cancel").onclick = () => send({ type: "cancel" });
    $("add-key").onclick = () => ed.edit({ op: "pose", time: timeOf(v.frame()) });
    $("add-contact").onclick = () => {
      const t = timeOf(v.frame());
      const h = 0.1 * T();
      ed.edit({ op: "contact", start: snap(Math.max(0, t - h)), end: snap(Math.min(T(), t + h)) });
    };
    $("delete").onclick = deleteSelected;
    $("win-auto").onclick = () => send({ type: "window", window: "auto" });
    $("win-whole").onclick = () => send({ type: "window", window: "whole" });
    function deleteSelected() {
      if (!selected) return;
      ed.edit(selected.kind === "constraint" ? { op: "delete", index: selected.index } : { op: "delete_contact", index: selected.index });
      selected = null;
    }
    window.addEventListener("keydown", (e) => {
      if (e.target && (e.target.tagName === "INPUT" || e.target.tagName === "SELECT")) return;
      const mod = e.ctrlKey || e.metaKey;
      if (mod && e.key.toLowerCase() === "z") {
        send({ type: e.shiftKey ? "redo" : "undo" });
        e.preventDefault();
      } else if (mod && e.key.toLowerCase() === "y") {
        send({ type: "redo" });
        e.preventDefault();
      } else if (e.key === "Delete" || e.key === "Backspace") {
        deleteSelected();
      }
    });

    function controlsPanel() {
      const box = $("controls");
      box.replaceChildren();
      const s = ed.scene;
      const row = (label, input) => {
        const l = document.createElement("label");
        l.textContent = label + " ";
        l.append(input);
        box.append(l);
      };
      const dur = document.createElement("input");
      dur.type = "number";
      dur.step = "0.05";
      dur.min = "0.05";
      dur.value = String(s.time.duration);
      dur.id = "duration";
      dur.onchange = () => ed.edit({ op: "duration", value: Number(dur.value) });
      row("duration (s)", dur);
      (s.objective || []).forEach((o, i) => {
        const w = document.createElement("input");
        w.type = "number";
        w.step = "any";
        w.min = "0";
        w.value = String(o.weight == null ? 1 : o.weight);
        w.className = "weight";
        w.title = termDescription(o.term);
        w.onchange = () => ed.edit({ op: "objective", index: i, weight: Number(w.value) });
        const x = document.createElement("button");
        x.textContent = "×";
        x.title = "remove this term";
        x.onclick = () => ed.edit({ op: "remove_objective", index: i });
        const l = document.createElement("span");
        l.className = "term";
        l.append(`${o.term}${o.body ? " (" + o.body + ")" : ""} × `, w, x);
        box.append(l);
      });
      const add = document.createElement("select");
      add.id = "add-term";
      add.append(new Option("+ style term …", ""));
      // the terms the task's registry describes: those that need nothing, and a body's for each body
      for (const t of ed.terms || []) {
        if (t.name === "track") continue; // (it follows a clip: `spacetime import` writes it)
        const label = `${t.name}: ${t.description}`;
        if (!t.params.length) add.append(new Option(label, JSON.stringify({ term: t.name })));
        else if (t.params.length === 1 && t.params[0] === "body")
          for (const b of v.data().bodies)
            add.append(new Option(`${t.name} (${b.name})`, JSON.stringify({ term: t.name, params: { body: b.name } })));
      }
      add.onchange = () => {
        if (add.value) ed.edit({ op: "add_objective", weight: 1.0, ...JSON.parse(add.value) });
      };
      box.append(add);
      $("undo").disabled = !ed.canUndo;
      $("redo").disabled = !ed.canRedo;
    }
    function termDescription(name) {
      const t = (ed.terms || []).find((x) => x.name === name);
      return t ? t.description : "";
    }

    rebuildHandles();
    return {
      sceneChanged() {
        controlsPanel();
        placeHandles(v.frame());
        drawTimeline();
      },
      motionChanged() {
        rebuildHandles();
        placeHandles(v.frame());
        drawTimeline();
        v.render();
      },
    };
  }

  connect();
}

function decodeF32(b64) {
  const bin = atob(b64);
  const bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Float32Array(bytes.buffer);
}
