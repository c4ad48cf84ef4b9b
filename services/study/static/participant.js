// The participant display: the world (path, waypoints, turn corner, goal pose, robot), the mode, the timer,
// the calibration prompts and the questionnaires. Keys pressed here act as the interface (keyboard emulation).
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const canvas = $("world"), ctx = canvas.getContext("2d");
  let session = null, trial = null, robot = null, promptShown = null, answered = null, cueTimer = null, audio = null;
  let formKey = "";

  // --- world ------------------------------------------------------------------------------
  function resize() {
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(window.innerWidth * dpr);
    canvas.height = Math.round(window.innerHeight * dpr);
    draw();
  }

  function transform(world) {
    const [W, H] = world, pad = 0.06;
    const s = Math.min(canvas.width * (1 - 2 * pad) / W, canvas.height * (1 - 2 * pad) / H);
    const ox = (canvas.width - s * W) / 2, oy = (canvas.height + s * H) / 2;
    return { s, X: (x) => ox + s * x, Y: (y) => oy - s * y };
  }

  function pose(ctx, X, Y, s, x, y, theta, fill, stroke, r) {
    ctx.save();
    ctx.translate(X(x), Y(y));
    ctx.rotate(-theta);
    ctx.fillStyle = fill; ctx.strokeStyle = stroke; ctx.lineWidth = Math.max(3, s * 0.12);
    ctx.beginPath(); ctx.arc(0, 0, r * s, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.fillStyle = stroke;  // heading: a wedge pointing along theta
    ctx.beginPath(); ctx.moveTo(r * s * 1.55, 0); ctx.lineTo(r * s * 0.35, -r * s * 0.55); ctx.lineTo(r * s * 0.35, r * s * 0.55); ctx.closePath(); ctx.fill();
    ctx.restore();
  }

  function draw() {
    const dpr = window.devicePixelRatio || 1;
    ctx.fillStyle = "#000"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    const g = trial && trial.geometry;
    const world = g ? g.world : [30, 20];
    const { s, X, Y } = transform(world);
    ctx.strokeStyle = "#555"; ctx.lineWidth = 2 * dpr; ctx.strokeRect(X(0), Y(world[1]), s * world[0], s * world[1]);
    if (g) {
      const wp = g.waypoints;
      ctx.strokeStyle = "#9ca3af"; ctx.lineWidth = Math.max(6, s * 0.35); ctx.lineJoin = "round"; ctx.lineCap = "round";
      ctx.beginPath(); wp.forEach(([x, y], i) => (i ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y)))); ctx.stroke();
      wp.forEach(([x, y], i) => {
        const turn = i === g.turn_corner, last = i === wp.length - 1;
        if (last) return;
        if (i === 0) label("start", X(x), Y(y) + s * 1.9, "#e5e7eb");
        ctx.fillStyle = turn ? "#b57edc" : "#e5e7eb"; ctx.strokeStyle = turn ? "#fff" : "#000"; ctx.lineWidth = Math.max(3, s * 0.1);
        ctx.beginPath(); ctx.arc(X(x), Y(y), s * (turn ? 0.9 : 0.45), 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
        if (turn) {  // the rotation to make here
          const r = s * 1.7, ccw = g.goal_orientation > g.start_orientation;
          ctx.strokeStyle = "#b57edc"; ctx.lineWidth = Math.max(4, s * 0.18);
          ctx.beginPath(); ctx.arc(X(x), Y(y), r, -g.start_orientation, -g.goal_orientation, ccw); ctx.stroke();
          const a = -g.goal_orientation, ex = X(x) + r * Math.cos(a), ey = Y(y) + r * Math.sin(a), t = a + (ccw ? -Math.PI / 2 : Math.PI / 2), h = s * 0.6;
          ctx.fillStyle = "#b57edc";
          ctx.beginPath(); ctx.moveTo(ex + h * Math.cos(t), ey + h * Math.sin(t));
          ctx.lineTo(ex + h * Math.cos(t + 2.3), ey + h * Math.sin(t + 2.3)); ctx.lineTo(ex + h * Math.cos(t - 2.3), ey + h * Math.sin(t - 2.3)); ctx.fill();
          label("turn here", X(x), Y(y) - s * 2.3, "#e9d5ff");
        }
      });
      const [gx, gy] = wp[wp.length - 1];
      ctx.strokeStyle = "#34d399"; ctx.lineWidth = Math.max(4, s * 0.15);
      ctx.beginPath(); ctx.arc(X(gx), Y(gy), s * 1.3, 0, 2 * Math.PI); ctx.stroke();
      pose(ctx, X, Y, s, gx, gy, g.goal_orientation, "rgba(52,211,153,0.35)", "#34d399", 0.8);
      label("goal", X(gx), Y(gy) + s * 2.4, "#a7f3d0");
    }
    if (robot) pose(ctx, X, Y, s, robot.x, robot.y, robot.theta, "#f97316", "#ffffff", 0.9);
  }

  function label(text, x, y, color) {
    const dpr = window.devicePixelRatio || 1;
    ctx.font = `700 ${Math.round(22 * dpr)}px DejaVu Sans, sans-serif`; ctx.textAlign = "center"; ctx.fillStyle = color;
    ctx.fillText(text, x, y);
  }

  // --- live feed -----------------------------------------------------------------------
  function onMessage(msg) {
    if (msg.type === "state") { session = msg.session; render(); }
    else if (msg.type === "robot") {
      robot = msg;
      $("mode-value").textContent = Study.MODE_NAMES[msg.mode] || msg.mode;
      $("elapsed").textContent = msg.elapsed_s.toFixed(1);
      draw();
    } else if (msg.type === "trial") {
      trial = msg;
      if (msg.geometry) $("limit").textContent = Math.round(msg.geometry.time_limit_s);
      $("timer").classList.toggle("hidden", !(msg.kind === "start"));
      if (msg.kind === "end" || msg.kind === "timeout" || msg.kind === "success") $("timer").classList.remove("hidden");
      render();
      draw();
    } else if (msg.type === "cue") cue(msg);
  }

  function cue(msg) {
    if (!msg.show) return;
    const box = $("cue");
    box.className = msg.outcome;
    box.textContent = msg.outcome === "filtered" ? "Command blocked" : `Corrected to ${msg.output}`;
    clearTimeout(cueTimer);
    cueTimer = setTimeout(() => box.classList.add("hidden"), 1400);
    if (msg.sound) beep(msg.outcome === "filtered" ? 330 : 660);
  }

  function beep(freq) {
    try {
      audio = audio || new AudioContext();
      const o = audio.createOscillator(), g = audio.createGain();
      o.frequency.value = freq; g.gain.value = 0.15;
      o.connect(g).connect(audio.destination); o.start(); o.stop(audio.currentTime + 0.15);
    } catch (e) { /* no audio device: the visual cue stands */ }
  }

  // --- stages --------------------------------------------------------------------------
  function show(id) {
    for (const s of ["wait", "phase1", "phase2", "questionnaire"]) $(s).classList.toggle("hidden", s !== id);
  }

  function trialLive() { return trial && trial.kind === "start"; }

  function render() {
    const st = session ? session.stage : "", p = session && session.prompt;
    const help = $("keys-help");
    help.textContent = session && session.keyboard ? bindingsText(session.bindings) : "";
    help.classList.toggle("hidden", !(session && session.keyboard && trialLive()));
    // the simulator says a trial runs: show the world unless a prompt or questionnaire is due
    if (trialLive() && !["phase1", "phase2", "tlx", "tlx_weights", "post", "done"].includes(st)) { show(null); return; }
    if (!session) { waitFor("Welcome", "The session has not started yet."); return; }
    if (session.paused && (st === "phase1" || st === "phase2")) { waitFor("Short break", "The experimenter paused the session."); return; }
    if (st === "phase1") {
      if (p) promptPhase1(p); else waitFor("Get ready", "The next picture comes in a moment.");
    } else if (st === "phase2") {
      if (p) promptPhase2(p); else waitFor("Get ready", "The next command comes in a moment.");
    } else if (st === "evaluation") {
      if (session.block_running) waitFor("Get ready", "The next trial starts in a moment.");
      else waitFor(`Block ${session.block + 1} of ${session.blocks}`, "Drive the robot along the path to the goal, turning at the violet corner. The experimenter will start the block.");
    } else if (["tlx", "tlx_weights", "post"].includes(st) && session.questionnaire) questionnaire(session.questionnaire);
    else if (st === "done") waitFor("Thank you!", "The session is complete.");
    else waitFor("Please wait", "The experimenter is preparing the next part.");
  }

  const KEY_NAMES = { ArrowUp: "↑", ArrowDown: "↓", ArrowLeft: "←", ArrowRight: "→", " ": "Space" };
  // The interface's keyboard emulation, from its plugin's bindings: "↑ puff (soft; hard with Shift) · …".
  function bindingsText(bindings) {
    return "Keys: " + (bindings || []).map(([k, what]) => `${KEY_NAMES[k] || k} ${what}`).join(" · ");
  }

  function waitFor(title, text) {
    $("wait-title").textContent = title; $("wait-text").textContent = text; show("wait");
  }

  function countdown(bar, p) {
    bar.style.transition = "none"; bar.style.width = (100 * p.remaining_s / p.window_s) + "%";
    requestAnimationFrame(() => requestAnimationFrame(() => { bar.style.transition = `width ${p.remaining_s}s linear`; bar.style.width = "0%"; }));
  }

  function promptPhase1(p) {
    show("phase1");
    if (promptShown === p.prompt_id) return;
    promptShown = p.prompt_id; answered = null;
    promptShown_t = performance.now() - (p.window_s - p.remaining_s) * 1000;
    Pictures.draw($("picture"), p.mode, p.target);
    const box = $("answers"); box.textContent = "";
    for (const [key, phi] of Object.entries(session.keys)) {
      box.append(Study.el("button", { type: "button", "data-key": key, onclick: () => answer(key) }, Study.el("span", { class: "key" }, key), phi));
    }
    countdown($("p1-bar"), p);
  }
  let promptShown_t = 0;

  function answer(key) {
    const p = session && session.prompt;
    if (!p || session.stage !== "phase1" || answered === p.prompt_id) return;
    const phi = session.keys[key];
    if (!phi) return;
    answered = p.prompt_id;
    for (const b of $("answers").children) b.classList.toggle("chosen", b.dataset.key === key);
    const rt = Math.max(0, (performance.now() - promptShown_t) / 1000);
    Study.send({ type: "answer", prompt_id: p.prompt_id, response: phi, rt_s: Math.min(rt, 3600), nonce: Study.nonce() });
  }

  function promptPhase2(p) {
    show("phase2");
    if (promptShown === p.prompt_id) return;
    promptShown = p.prompt_id;
    $("p2-command").textContent = p.target;
    $("p2-help").textContent = session.keyboard ? bindingsText(session.bindings) : "Use your interface now.";
    countdown($("p2-bar"), p);
  }

  // --- questionnaires ----------------------------------------------------------------
  function scale(name, points, labels, start) {
    const box = Study.el("div", { class: "scale" + (points === 7 ? " likert" : ""), role: "radiogroup" });
    for (let i = 0; i < points; i++) {
      const v = start + i * (points === 21 ? 5 : 1);
      box.append(Study.el("label", {}, Study.el("input", { type: "radio", name, value: v, "aria-label": labels ? labels(v) : String(v) }), Study.el("span", {}, v)));
    }
    return box;
  }

  function questionnaire(q) {
    const key = q.instrument + ":" + (q.block ?? "") + ":" + (q.done || []).join(",");
    show("questionnaire");
    if (formKey === key) return;
    formKey = key;
    Study.clearToasts();  // the last form's messages no longer apply (and must not cover this one)
    const form = $("q-form"); form.textContent = "";
    if (q.instrument === "nasa_tlx") {
      form.append(Study.el("h1", {}, `How was block ${q.block + 1}?`), Study.el("p", { class: "question" }, "Click a box on each scale. Leave a scale empty if you prefer not to answer."));
      for (const it of q.items) {
        form.append(Study.el("fieldset", { "data-item": it.id }, Study.el("legend", {}, it.title), Study.el("p", { class: "question" }, it.prompt),
          scale("tlx-" + it.id, 21, (v) => `${it.title} ${v} of 100`, 0), Study.el("div", { class: "ends" }, Study.el("span", {}, it.low), Study.el("span", {}, it.high))));
      }
      form.append(actions(() => ({ type: "submit", instrument: "nasa_tlx", block: q.block, values: q.items.map((it) => radio("tlx-" + it.id)) })));
    } else if (q.instrument === "nasa_tlx_weights") {
      form.append(Study.el("h1", {}, "Which mattered more to the workload?"));
      q.pairs.forEach(([a, b], i) => {
        const name = "pair-" + i;
        form.append(Study.el("fieldset", {}, Study.el("legend", {}, `${i + 1} of ${q.pairs.length}`),
          Study.el("div", { class: "row" }, ...[a, b].map((x) => Study.el("label", { class: "check" }, Study.el("input", { type: "radio", name, value: x.id }), x.title)))));
      });
      form.append(actions(() => ({ type: "submit", instrument: "nasa_tlx_weights", answers: q.pairs.map((_, i) => radio("pair-" + i) ?? "") })));
    } else if (q.instrument === "post") {
      const done = q.done || [];
      if (!done.includes("ranking")) {
        form.append(Study.el("h1", {}, "Rank the three conditions"), Study.el("p", { class: "question" }, "For each question, choose which condition comes first, second and third."));
        for (const it of q.ranking) {
          const grid = Study.el("div", { class: "rank" });
          q.conditions.forEach((_, r) => {
            const sel = Study.el("select", { name: `rank-${it.id}-${r}`, "aria-label": `${it.title}: rank ${r + 1}` }, Study.el("option", { value: "" }, "— choose —"),
              ...q.conditions.map((c) => Study.el("option", { value: c.id }, c.title)));
            grid.append(Study.el("label", {}, `${r + 1}.`), sel);
          });
          form.append(Study.el("fieldset", {}, Study.el("legend", {}, it.prompt), Study.el("p", { class: "question" }, `1 = ${it.low}, ${q.conditions.length} = ${it.high}`), grid));
        }
        form.append(actions(() => ({
          type: "submit", instrument: "ranking",
          orders: q.ranking.map((it) => { const o = q.conditions.map((_, r) => form.elements[`rank-${it.id}-${r}`].value); return o.every((v) => !v) ? [] : o; }),
        })));
      } else {
        form.append(Study.el("h1", {}, "How much do you agree?"), Study.el("p", { class: "question" }, "1 = strongly disagree, 7 = strongly agree."));
        for (const c of q.conditions) {
          const fs = Study.el("fieldset", {}, Study.el("legend", {}, c.title));
          for (const st of q.likert) fs.append(Study.el("p", { class: "question" }, st.prompt), scale(`lk-${c.id}:${st.id}`, 7, (v) => `${st.title}, ${c.title}: ${v} of 7`, 1));
          form.append(fs);
        }
        form.append(actions(() => ({ type: "submit", instrument: "likert", values: q.likert_items.map((id) => radio("lk-" + id)) })));
      }
    }
  }

  function radio(name) {
    const checked = document.querySelector(`input[name="${CSS.escape(name)}"]:checked`);
    return checked ? Number.isNaN(Number(checked.value)) ? checked.value : Number(checked.value) : null;
  }

  function actions(build) {
    const button = Study.el("button", { type: "submit", id: "q-submit" }, "Submit");
    const form = $("q-form");
    form.onsubmit = (ev) => {
      ev.preventDefault();
      button.disabled = true;  // one click, one submission; the server refuses a replay anyway
      const req = build(); req.nonce = Study.nonce();
      Study.send(req);
      setTimeout(() => { button.disabled = false; }, 1500);
    };
    return Study.el("div", { class: "actions" }, button);
  }

  // --- keys ---------------------------------------------------------------------------
  function typing(ev) { return ev.target && (ev.target.tagName === "SELECT" || ev.target.tagName === "INPUT"); }

  window.addEventListener("keydown", (ev) => {
    if (ev.repeat || typing(ev)) return;
    if (session && session.stage === "phase1" && session.keys[ev.key]) { answer(ev.key); ev.preventDefault(); return; }
    if (session && (session.stage === "phase2" || session.stage === "evaluation")) {
      if (["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight", " "].includes(ev.key)) ev.preventDefault();
      Study.send({ type: "key", key: ev.key, down: true });
    }
  });
  window.addEventListener("keyup", (ev) => {
    if (typing(ev)) return;
    if (session && (session.stage === "phase2" || session.stage === "evaluation")) Study.send({ type: "key", key: ev.key, down: false });
  });
  window.addEventListener("blur", () => Study.send({ type: "release_keys" }));
  document.addEventListener("visibilitychange", () => { if (document.hidden) Study.send({ type: "release_keys" }); });
  window.addEventListener("resize", resize);

  // Where a world point is drawn, in CSS pixels (for tests and for debugging the display).
  window.studyView = {
    toScreen(x, y) {
      const { X, Y } = transform((trial && trial.geometry && trial.geometry.world) || [30, 20]), dpr = window.devicePixelRatio || 1;
      return [X(x) / dpr, Y(y) / dpr];
    },
    pixel(x, y) {
      const { X, Y } = transform((trial && trial.geometry && trial.geometry.world) || [30, 20]);
      return Array.from(ctx.getImageData(Math.round(X(x)), Math.round(Y(y)), 1, 1).data);
    },
  };

  resize();
  Study.connect("participant", onMessage);
})();
