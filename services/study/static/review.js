// The model review page: heatmaps of both fitted distributions, the proficiency check and the data-quality report.
"use strict";

(() => {
  const $ = (id) => document.getElementById(id);
  const el = Study.el, NS = "http://www.w3.org/2000/svg";
  const SHORT = { "Hard Puff": "HP", "Hard Sip": "HS", "Soft Puff": "SP", "Soft Sip": "SS", "Soft-Hard Puff Deadband": "PDB", "Soft-Hard Sip Deadband": "SDB" };
  const ACTION = { move_p: "move +", move_n: "move −", mode_r: "mode ↻", mode_l: "mode ↺" };
  let review = null;

  function svg(tag, attrs, text) {
    const e = document.createElementNS(NS, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    return e;
  }

  // Single-hue ramp white → dark blue (readable in grey scale and for colour-blind readers).
  function color(p) {
    const t = Math.max(0, Math.min(1, p));
    const c = [[255, 255, 255], [11, 79, 156]];
    return `rgb(${c[0].map((a, i) => Math.round(a + t * (c[1][i] - a))).join(",")})`;
  }

  function heatmap(title, rows, cols, values, truth) {
    const cw = 68, ch = 48, left = 92, top = 40;
    const w = left + cw * cols.length + 8, h = top + ch * rows.length + 8;
    const s = svg("svg", { width: w, height: h, viewBox: `0 0 ${w} ${h}`, role: "img", "aria-label": title });
    cols.forEach((c, j) => s.append(svg("text", { x: left + cw * j + cw / 2, y: top - 14, "text-anchor": "middle", "font-size": 18, "font-weight": 700, fill: "#111" }, SHORT[c] || c)));
    rows.forEach((r, i) => {
      s.append(svg("text", { x: left - 10, y: top + ch * i + ch / 2 + 6, "text-anchor": "end", "font-size": 18, "font-weight": 700, fill: "#111" }, ACTION[r] || SHORT[r] || r));
      cols.forEach((c, j) => {
        const p = values[i][j], x = left + cw * j, y = top + ch * i;
        s.append(svg("rect", { x, y, width: cw, height: ch, fill: color(p), stroke: "#9ca3af", "stroke-width": 1 }));
        s.append(svg("text", { x: x + cw / 2, y: y + ch / 2 + 7, "text-anchor": "middle", "font-size": 20, "font-weight": 700, fill: p > 0.65 ? "#fff" : "#111" }, p.toFixed(2)));
        if (truth && truth(i, j)) s.append(svg("rect", { x: x + 3, y: y + 3, width: cw - 6, height: ch - 6, fill: "none", stroke: "#f5a300", "stroke-width": 5 }));
      });
    });
    const fig = el("figure", { class: "map" }, el("figcaption", {}, title));
    fig.append(s);
    return fig;
  }

  function table(node, rows, cols) {
    node.textContent = "";
    node.append(el("thead", {}, el("tr", {}, ...cols.map((c) => el("th", {}, c[1])))));
    const body = el("tbody");
    for (const r of rows) body.append(el("tr", {}, ...cols.map((c) => el("td", {}, String(r[c[0]])))));
    node.append(body);
  }

  function render(r) {
    review = r;
    $("who").textContent = r.participant || "–";
    $("error").classList.toggle("hidden", r.ok);
    $("error").textContent = r.ok ? "" : r.error;
    if (r.fit) { $("counting").value = r.fit.counting; $("deadband").value = r.fit.deadband; $("smoothing").value = r.fit.smoothing; }
    if (!r.ok) return;
    const p = r.proficiency;
    $("prof").textContent = "";
    $("prof").append(el("p", {}, el("span", { class: "badge " + (p.passed ? "ok" : "bad") }, p.passed ? "Proficient" : "Not proficient")),
      el("p", {}, `Largest L2 distance to the true mapping: ${p.max_l2.toFixed(3)} at ${p.worst} (threshold ${p.threshold}).`));
    $("saved").textContent = "";
    $("saved").append(el("p", { id: "calibration" }, el("span", { class: "badge " + (r.calibration.kind === "full" ? "ok" : "warn") },
      r.calibration.kind === "full" ? "Full calibration" : "Partial calibration"), " " + r.calibration.line),
      el("p", {}, r.model_ref ? el("span", { class: "badge ok" }, `Saved as ${r.model_ref}`) : el("span", { class: "badge warn" }, "Not saved")),
      el("p", { class: "muted" }, `sha256 ${r.digest.slice(0, 16)}…`));
    const ui = $("ui-maps"); ui.textContent = "";
    r.modes.forEach((m, mi) => ui.append(heatmap(`Mode ${Study.MODE_NAMES[m] || m}`, r.actions, r.phi, r.p_ui_given_a[mi], (i, j) => r.truth[m][r.actions[i]] === r.phi[j])));
    const um = $("um-maps"); um.textContent = "";
    um.append(heatmap("Rows: command asked (φi) · columns: measured (φm)", r.phi, r.measured, r.p_um_given_ui, (i, j) => r.phi[i] === r.measured[j]));
    const warn = $("warnings"); warn.textContent = "";
    if (!r.quality.warnings.length) warn.append(el("p", {}, el("span", { class: "badge ok" }, "No warnings")));
    for (const w of r.quality.warnings) warn.append(el("p", { class: "notice" }, w));
    const byRow = Object.fromEntries(r.quality.internal.map((q) => [q.row, q]));
    table($("q1"), r.actions.map((a) => Object.fromEntries([["action", ACTION[a] || a], ...r.modes.map((m) => [m, `${byRow[m + "/" + a].answered} / ${byRow[m + "/" + a].prompts}`])])),
      [["action", "Action"], ...r.modes.map((m) => [m, `Mode ${Study.MODE_NAMES[m] || m}`])]);
    table($("q2"), r.quality.distortion, [["row", "Command"], ["prompts", "Prompts"], ["answered", "Answered"], ["samples", "Samples"], ["blows", "Blows"], ["deadband_samples", "Deadband"]]);
  }

  async function load() {
    const res = await fetch("/api/review");
    render(await res.json());
  }

  $("fit").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const smoothing = Number($("smoothing").value);
    if (!Number.isFinite(smoothing)) { Study.toast("Smoothing must be a number from 0 to 1."); return; }
    const res = await Study.api({ type: "fit", counting: $("counting").value, deadband: $("deadband").value, smoothing });
    if (res.ok) load();
  });
  $("save").addEventListener("click", async () => {
    const res = await Study.api({ type: "save_model", notes: $("mnotes").value, nonce: Study.nonce() });
    if (res.ok) { Study.toast("Model saved and announced.", "info"); load(); }
  });

  Study.connect("console", (msg) => { if (msg.type === "state" && msg.session && msg.session.stage === "review") load(); });
  load();
})();
