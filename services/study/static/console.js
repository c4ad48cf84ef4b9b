// The experimenter console: participants, service health, and the protocol's next step.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const el = Study.el;
  let state = null, interventions = 0;
  const ORDER = ["created", "phase1", "phase2", "review", "evaluation", "post", "done"];
  const STEP_OF = { phase1_done: "phase1", tlx: "evaluation", tlx_weights: "evaluation" };

  function advance(step, override, prior) { return Study.api({ type: "advance", step, override: !!override, prior: !!prior }); }

  function stoppingRule(st) {
    // The stopping rule of phase 2 with the prior: the expected change of one more prompt per command, and its verdict.
    if (!st) return null;
    if (st.error) return el("p", { class: "stalled", id: "stopping" }, st.error);
    const rows = Object.keys(st.expected).map((k) => {
      const v = st.expected[k];
      return el("tr", { class: v !== null && v < st.threshold ? "" : "warn" }, el("td", {}, k), el("td", {}, String(st.prompts[k] || 0)),
        el("td", {}, v === null ? "no data yet" : v.toFixed(3)));
    });
    return el("div", { id: "stopping" },
      el("p", {}, el("span", { class: "badge " + (st.stop ? "ok" : "warn") }, st.stop ? "Stop: one more prompt would change the model little" : `Go on: next ${st.next}`),
        ` threshold ${st.threshold} (expected change of a row from one more prompt)`),
      el("table", {}, el("thead", {}, el("tr", {}, el("th", {}, "command"), el("th", {}, "prompts"), el("th", {}, "expected change"))), el("tbody", {}, ...rows)));
  }

  function button(text, onclick, cls, id) { return el("button", { type: "button", class: cls || "", id: id || null, onclick }, text); }

  function render() {
    const sel = $("iface");
    if (state && !sel.options.length) {
      for (const i of state.interfaces) sel.append(el("option", { value: i, selected: i === state.default_interface }, i));
      const order = $("order");
      for (let k = 0; k < 6; k++) order.append(el("option", { value: k }, `Order ${k + 1}`));
    }
    const list = $("plist"); list.textContent = "";
    for (const p of (state && state.participants) || []) {
      const active = state.session && state.session.participant === p.participant;
      list.append(el("tr", {}, el("td", {}, p.participant), el("td", {}, Study.STAGE_NAMES[p.stage] || p.stage),
        el("td", {}, active ? el("span", { class: "badge ok" }, "active") : button("Resume", () => Study.api({ type: "select_participant", participant: p.participant }), "secondary"))));
    }
    const s = state && state.session;
    $("no-session").classList.toggle("hidden", !!s);
    $("session").classList.toggle("hidden", !s);
    if (!s) return;
    $("cue-setting").value = s.cue;
    $("s-participant").textContent = s.participant;
    $("s-interface").textContent = `${s.interface}${s.keyboard ? " · page keyboard" : " · device"} · ${Study.STAGE_NAMES[s.stage]}`;
    $("s-paused").classList.toggle("hidden", !s.paused);
    const now = STEP_OF[s.stage] || s.stage, steps = $("steps");
    steps.textContent = "";
    for (const st of ORDER) {
      const cls = ORDER.indexOf(st) < ORDER.indexOf(now) ? "done" : st === now ? "now" : "";
      steps.append(el("li", { class: cls }, Study.STAGE_NAMES[st]));
    }
    const body = $("s-body"), acts = $("s-actions");
    body.textContent = ""; acts.textContent = "";
    const notice = $("s-notice");
    notice.classList.toggle("hidden", !s.notice); notice.textContent = s.notice;
    const pause = () => s.paused ? button("Continue", () => advance("continue")) : button("Pause", () => advance("pause"), "secondary");
    const p = s.prompt;
    switch (s.stage) {
      case "created":
        body.append(el("p", {}, `Block order: ${s.block_order.join(", ")}.`), el("p", {}, "Phase 1 shows a picture of an action; the participant answers with keys 1–4 within the time limit."));
        acts.append(button("Begin phase 1", () => advance("phase1"), "", "begin-phase1"));
        break;
      case "phase1":
      case "phase2": {
        const done = s.phase_total - s.queue - (p ? 1 : 0);
        body.append(el("p", { class: "big" }, `${Study.STAGE_NAMES[s.stage]}${s.stage === "phase1" ? ` · attempt ${s.phase1_attempt}` : ""}`),
          el("p", {}, s.prior ? `With the population prior · ${s.queue} prompt(s) queued` + (p ? ` · showing: ${p.target}` : "")
            : `Prompt ${Math.max(0, done) + (p ? 1 : 0)} of ${Math.max(s.phase_total, done + s.queue + (p ? 1 : 0))}` + (p ? ` · showing: ${p.mode ? p.mode + " / " : ""}${p.target}` : "")));
        if (s.stage === "phase2" && s.prior) {
          body.append(stoppingRule(s.stopping));
          acts.append(button("End phase 2 now", () => advance("stop_phase2"), s.stopping && s.stopping.stop ? "" : "secondary", "stop-phase2"));
        }
        acts.append(pause());
        break;
      }
      case "phase1_done": {
        const c = s.phase1_check;
        body.append(el("p", {}, el("span", { class: "badge " + (c.passed ? "ok" : "bad") }, c.passed ? "Proficient" : "Not proficient"),
          ` max L2 distance ${c.max_l2.toFixed(3)} at ${c.worst} (threshold ${c.threshold}) · attempt ${s.phase1_attempt} of ${s.phase1_max_attempts}`));
        acts.append(button("Repeat phase 1", () => advance("phase1"), c.passed ? "secondary" : "", "repeat-phase1"));
        if (c.passed) acts.append(button("Continue to phase 2", () => advance("phase2"), "", "begin-phase2"));
        else acts.append(button("Continue anyway…", () => { if (confirm("Phase 1 is not passed. Continue to phase 2 anyway?")) advance("phase2", true); }, "danger", "begin-phase2"));
        if (s.prior_offered) acts.append(button("Phase 2 with the prior (short)", () => {
          if (c.passed || confirm("Phase 1 is not passed. Continue to phase 2 anyway?")) advance("phase2", !c.passed, true);
        }, "secondary", "begin-phase2-prior"));
        break;
      }
      case "review":
        if (s.prior) body.append(el("p", {}, el("span", { class: "badge warn", id: "partial" }, "Partial calibration"), " fitted with the population prior: the model says so in its metadata."));
        body.append(el("p", {}, "Check the fitted model on the review page, then save it to the model store."),
          el("p", {}, s.model_ref ? el("span", { class: "badge ok" }, `Saved as ${s.model_ref}`) : el("span", { class: "badge warn" }, "Not saved yet")));
        acts.append(el("a", { href: "/review", target: "review", class: "big", id: "open-review" }, "Open the model review ↗"));
        acts.append(button("Begin the evaluation", () => advance("evaluation"), "", "begin-evaluation"));
        if (!s.model_ref) acts.lastChild.disabled = true;
        break;
      case "evaluation":
        body.append(el("p", { class: "big" }, `Block ${s.block + 1} of ${s.blocks} · ${s.condition}`),
          el("p", {}, s.block_running ? `Trial ${Math.min(s.slot + 1, s.trials_per_block)} of ${s.trials_per_block}` + (s.running ? ` · running ${s.running}` : " · next trial shortly") + ` · interventions this trial: ${interventions}` : "Ready. Start the block when the participant is."));
        if (s.stalled) body.append(el("p", { class: "stalled" }, s.stalled));
        if (!s.block_running) acts.append(button(`Start block ${s.block + 1}`, () => advance("block"), "", "start-block"));
        else {
          acts.append(pause());
          if (s.running) acts.append(button("Stop trial", () => advance("stop_trial"), "danger"), button("Stop and re-run trial", () => advance("rerun_trial"), "secondary"));
          if (s.stalled) acts.append(button("Retry the start", () => advance("retry_start")));
        }
        acts.append(s.adaptation_frozen
          ? button("Resume adaptation", () => Study.api({ type: "adaptation", frozen: false }), "secondary", "adaptation")
          : button("Freeze adaptation", () => Study.api({ type: "adaptation", frozen: true }), "secondary", "adaptation"));
        if (s.adaptation_frozen) body.append(el("p", {}, el("span", { class: "badge warn" }, "Adaptation frozen"), " the model in use stays as it is."));
        break;
      case "tlx":
        body.append(el("p", { class: "big" }, `Block ${s.block + 1} done: NASA-TLX on the participant display.`));
        break;
      case "tlx_weights":
        body.append(el("p", { class: "big" }, "The NASA-TLX pairwise comparisons are on the participant display."));
        break;
      case "post":
        body.append(el("p", { class: "big" }, "Post-session ranking and statements on the participant display."), el("p", {}, `Done: ${s.questionnaire.done.join(", ") || "none yet"}.`));
        break;
      case "done":
        body.append(el("p", { class: "big" }, "Session complete. Everything is in the lake."));
        break;
    }
    const res = $("results"); res.textContent = "";
    $("results-panel").classList.toggle("hidden", !s.results.length);
    for (const r of s.results) {
      res.append(el("tr", {}, el("td", {}, r.trial_id), el("td", {}, r.block + 1), el("td", {}, r.condition), el("td", {}, r.time_s.toFixed(1) + " s"),
        el("td", {}, r.discarded ? el("span", { class: "badge warn" }, "re-run") : el("span", { class: "badge " + (r.success ? "ok" : "bad") }, r.success ? "success" : "failed"))));
    }
  }

  function renderHealth(h) {
    const body = $("health"); body.textContent = "";
    for (const s of h.services) {
      body.append(el("tr", {}, el("td", {}, el("span", { class: "dot " + (s.ok ? "ok" : "bad"), "aria-hidden": "true" }), s.service, s.note ? el("span", { class: "muted" }, ` (${s.note})`) : null),
        el("td", {}, s.instance), el("td", {}, s.age_s === null ? "–" : `${s.age_s.toFixed(1)} s ago`)));
    }
    $("missing").textContent = "";
    if (h.missing.length) $("missing").append(el("p", { class: "stalled" }, `Not running: ${h.missing.join(", ")}`));
    else $("missing").append(el("p", {}, el("span", { class: "badge ok" }, "All services running")));
  }

  $("create").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const order = $("order").value;
    const res = await Study.api({
      type: "create_participant", participant: $("pid").value.trim(), interface: $("iface").value, keyboard: $("kbd").checked,
      order: order === "" ? null : Number(order), notes: $("notes").value, nonce: Study.nonce(),
    });
    if (res.ok) { $("pid").value = ""; $("notes").value = ""; Study.toast("Participant created.", "info"); }
  });
  $("cue-setting").addEventListener("change", () => Study.api({ type: "settings", cue: $("cue-setting").value }));

  Study.connect("console", (msg) => {
    if (msg.type === "state") { state = msg; render(); }
    else if (msg.type === "health") renderHealth(msg);
    else if (msg.type === "cue") { interventions = msg.count; }
    else if (msg.type === "trial" && msg.kind === "start") { interventions = 0; }
  });
})();
