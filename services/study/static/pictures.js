// Phase 1 action graphics: the robot in a mode with the motion or mode switch it should make.
"use strict";

const Pictures = (() => {
  const MODES = ["x", "y", "t"];
  const NAME = { x: "X", y: "Y", t: "θ" };

  function arrow(ctx, x0, y0, x1, y1, color, width) {
    const a = Math.atan2(y1 - y0, x1 - x0), head = width * 3;
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = width; ctx.lineCap = "round";
    ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1 - head * Math.cos(a) * 0.8, y1 - head * Math.sin(a) * 0.8); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(x1, y1);
    ctx.lineTo(x1 - head * Math.cos(a - 0.45), y1 - head * Math.sin(a - 0.45));
    ctx.lineTo(x1 - head * Math.cos(a + 0.45), y1 - head * Math.sin(a + 0.45));
    ctx.closePath(); ctx.fill();
  }

  function arcArrow(ctx, cx, cy, r, from, to, ccw, color, width) {
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = width; ctx.lineCap = "round";
    ctx.beginPath(); ctx.arc(cx, cy, r, from, to, ccw); ctx.stroke();
    const ex = cx + r * Math.cos(to), ey = cy + r * Math.sin(to);
    const tangent = to + (ccw ? -Math.PI / 2 : Math.PI / 2), head = width * 3;
    ctx.beginPath(); ctx.moveTo(ex + head * Math.cos(tangent), ey + head * Math.sin(tangent));
    ctx.lineTo(ex + head * 0.6 * Math.cos(tangent + 2.2), ey + head * 0.6 * Math.sin(tangent + 2.2));
    ctx.lineTo(ex + head * 0.6 * Math.cos(tangent - 2.2), ey + head * 0.6 * Math.sin(tangent - 2.2));
    ctx.closePath(); ctx.fill();
  }

  function robot(ctx, x, y, r, heading) {
    ctx.fillStyle = "#d35400"; ctx.strokeStyle = "#000"; ctx.lineWidth = 4;
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    ctx.strokeStyle = "#fff"; ctx.lineWidth = 6;
    ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + r * Math.cos(heading), y - r * Math.sin(heading)); ctx.stroke();
  }

  function modeBadge(ctx, w, mode) {
    ctx.fillStyle = "#111"; ctx.fillRect(w - 190, 16, 174, 92);
    ctx.fillStyle = "#fff"; ctx.font = "700 22px DejaVu Sans, sans-serif"; ctx.textAlign = "center";
    ctx.fillText("MODE", w - 103, 44);
    ctx.font = "800 48px DejaVu Sans, sans-serif"; ctx.fillText(NAME[mode], w - 103, 96);
  }

  function cycle(ctx, cx, cy, mode, dir) {
    const R = 120, pos = {};
    MODES.forEach((m, i) => {
      const a = -Math.PI / 2 + i * 2 * Math.PI / 3;
      pos[m] = [cx + R * Math.cos(a), cy + R * Math.sin(a)];
    });
    const next = MODES[(MODES.indexOf(mode) + (dir > 0 ? 1 : 2)) % 3];
    const [x0, y0] = pos[mode], [x1, y1] = pos[next];
    const d = Math.hypot(x1 - x0, y1 - y0), ux = (x1 - x0) / d, uy = (y1 - y0) / d;
    arrow(ctx, x0 + ux * 52, y0 + uy * 52, x1 - ux * 52, y1 - uy * 52, "#0b4f9c", 10);
    for (const m of MODES) {
      const [x, y] = pos[m];
      ctx.fillStyle = m === mode ? "#0b4f9c" : (m === next ? "#fff" : "#e5e7eb");
      ctx.strokeStyle = "#000"; ctx.lineWidth = m === next ? 6 : 3;
      ctx.beginPath(); ctx.arc(x, y, 44, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
      ctx.fillStyle = m === mode ? "#fff" : "#000"; ctx.font = "800 40px DejaVu Sans, sans-serif"; ctx.textAlign = "center"; ctx.textBaseline = "middle";
      ctx.fillText(NAME[m], x, y + 2);
    }
    ctx.textBaseline = "alphabetic";
    return next;
  }

  // Draw (mode, action) on a canvas; returns the sentence a screen reader announces.
  function draw(canvas, mode, action) {
    const ctx = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, w, h);
    const cx = w / 2 - 60, cy = h / 2 + 10;
    let text;
    if (action === "move_p" || action === "move_n") {
      const sign = action === "move_p" ? 1 : -1;
      robot(ctx, cx, cy, 48, 0);
      if (mode === "x") { arrow(ctx, cx + sign * 66, cy, cx + sign * 270, cy, "#0a6b2d", 14); text = sign > 0 ? "move right (+x)" : "move left (−x)"; }
      else if (mode === "y") { arrow(ctx, cx, cy - sign * 66, cx, cy - sign * 170, "#0a6b2d", 14); text = sign > 0 ? "move up (+y)" : "move down (−y)"; }
      else { arcArrow(ctx, cx, cy, 110, sign > 0 ? 0.2 : -0.2, sign > 0 ? -2.6 : 2.6, sign > 0, "#0a6b2d", 14); text = sign > 0 ? "turn counter-clockwise (+θ)" : "turn clockwise (−θ)"; }
    } else {
      const dir = action === "mode_r" ? 1 : -1;
      const next = cycle(ctx, cx, cy, mode, dir);
      text = `switch mode ${dir > 0 ? "clockwise" : "counter-clockwise"}: ${NAME[mode]} to ${NAME[next]}`;
    }
    modeBadge(ctx, w, mode);
    ctx.fillStyle = "#111"; ctx.font = "700 30px DejaVu Sans, sans-serif"; ctx.textAlign = "left";
    ctx.fillText(text, 24, h - 24);
    canvas.setAttribute("aria-label", `In mode ${NAME[mode]}: ${text}`);
    return text;
  }

  return { draw, robot };
})();
