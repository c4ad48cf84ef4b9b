// Shared by the study pages: the live socket, requests, toasts. No build step, no framework.
"use strict";

const Study = (() => {
  let socket = null;
  let handlers = [];
  let role = "console";
  let retry = 500;

  function connect(asRole, onMessage) {
    role = asRole;
    handlers.push(onMessage);
    open();
  }

  function open() {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    socket = new WebSocket(`${proto}://${location.host}/ws?role=${role}`);
    socket.onopen = () => { retry = 500; document.body.dataset.connected = "yes"; };
    socket.onmessage = (ev) => {
      let msg;
      try { msg = JSON.parse(ev.data); } catch (e) { return; }
      if (msg.type === "error") toast(msg.message);
      for (const h of handlers) h(msg);
    };
    socket.onclose = () => {
      document.body.dataset.connected = "no";
      setTimeout(open, retry);
      retry = Math.min(retry * 2, 5000);
    };
  }

  function send(obj) {
    if (socket && socket.readyState === WebSocket.OPEN) {
      socket.send(JSON.stringify(obj));
      return true;
    }
    toast("Not connected to the study service; retrying.");
    return false;
  }

  // Console actions go through POST /api, so the answer (ok or the reason it was refused) comes back to the caller.
  async function api(obj) {
    try {
      const res = await fetch("/api", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(obj) });
      const data = await res.json();
      if (!data.ok) toast(data.error);
      return data;
    } catch (e) {
      toast("The study service did not answer: " + e.message);
      return { ok: false, error: String(e) };
    }
  }

  function nonce() {
    const a = new Uint8Array(12);
    crypto.getRandomValues(a);
    return Array.from(a, (b) => b.toString(16).padStart(2, "0")).join("");
  }

  function toast(text, kind) {
    const box = document.getElementById("toasts");
    if (!box) return;
    const el = document.createElement("div");
    el.className = "toast" + (kind ? " " + kind : "");
    el.setAttribute("role", kind === "info" ? "status" : "alert");
    el.textContent = text;
    el.addEventListener("click", () => el.remove());
    box.appendChild(el);
    setTimeout(() => el.remove(), 7000);
  }

  function clearToasts() {
    const box = document.getElementById("toasts");
    if (box) box.textContent = "";
  }

  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === "class") e.className = v;
      else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
      else if (v !== false && v !== null && v !== undefined) e.setAttribute(k, v === true ? "" : v);
    }
    for (const c of children.flat()) if (c !== null && c !== undefined) e.append(c.nodeType ? c : String(c));
    return e;
  }

  const MODE_NAMES = { x: "X", y: "Y", t: "θ" };
  const STAGE_NAMES = {
    created: "New session", phase1: "Phase 1: internal model", phase1_done: "Phase 1: check", phase2: "Phase 2: commands",
    review: "Model review", evaluation: "Evaluation", tlx: "NASA-TLX", tlx_weights: "TLX comparisons", post: "Post-session", done: "Done",
  };

  return { connect, send, api, nonce, toast, clearToasts, el, MODE_NAMES, STAGE_NAMES };
})();
