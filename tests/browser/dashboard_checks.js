// Geometry checks for tests/browser/test_dashboard_polish.py, added to every page with
// add_init_script: plain functions on window.__checks, called by pg.evaluate.
window.__checks = {
  /** Elements sticking out of the viewport, skipping those inside a scroll container that
   * itself fits (a wide table in its .scroll box is scrolled, not cut). */
  overflow() {
    const W = window.innerWidth;
    const clipped = (e) => {
      for (let p = e.parentElement; p && p !== document.body; p = p.parentElement) {
        if (getComputedStyle(p).overflowX !== "visible" && p.getBoundingClientRect().right <= W + 0.5) return true;
      }
      return false;
    };
    const out = [];
    for (const e of document.querySelectorAll("body *")) {
      const r = e.getBoundingClientRect();
      if (!r.width || !r.height || getComputedStyle(e).visibility === "hidden") continue;
      const cls = e.className?.baseVal ?? e.className;
      if (r.right > W + 0.5 && !clipped(e)) out.push(`${e.tagName.toLowerCase()}#${e.id}.${cls} right ${Math.round(r.right)}`);
    }
    return { scrollWidth: document.documentElement.scrollWidth, innerWidth: W, outside: out.slice(0, 10) };
  },

  /** Pairs of y-axis titles of one chart whose boxes intersect (stacked panels). */
  titleOverlaps(id) {
    const plot = document.getElementById(id);
    const titles = [...plot.querySelectorAll(".infolayer text")].filter((t) => /^y\d*title$/.test(t.getAttribute("class")));
    const boxes = titles.map((t) => ({ text: t.textContent, r: t.getBoundingClientRect() })).filter((b) => b.r.width);
    const hits = [];
    for (let i = 0; i < boxes.length; i += 1) {
      for (let j = i + 1; j < boxes.length; j += 1) {
        const a = boxes[i].r;
        const b = boxes[j].r;
        if (a.left < b.right && b.left < a.right && a.top < b.bottom && b.top < a.bottom) hits.push(`${boxes[i].text} / ${boxes[j].text}`);
      }
    }
    return { count: boxes.length, hits };
  },

  /** Every drop-down in main: its right edge, its section's, its title and chosen text. */
  selects() {
    return [...document.querySelectorAll("main select")].map((s) => {
      const box = (s.closest("section, .toolbar") || document.body).getBoundingClientRect();
      return { id: s.id, right: s.getBoundingClientRect().right, box: box.right, title: s.title, text: s.selectedOptions[0]?.textContent ?? "" };
    });
  },

  /** The spectrum chart's right edge and the rightmost edge of its right axis's labels. */
  rightAxis(id) {
    const c = document.getElementById(id);
    const labels = [...c.querySelectorAll(".y2tick text, .infolayer text.y2title")].map((t) => t.getBoundingClientRect());
    return { right: c.getBoundingClientRect().right, n: labels.length, maxRight: Math.max(...labels.map((r) => r.right)) };
  },

  /** The x arrays of the line traces of the charts named. */
  lineX(ids) {
    return Object.fromEntries(ids.map((id) => [id, document.getElementById(id).data.filter((t) => t.mode === "lines").map((t) => t.x)]));
  },

  /** The trace builder's spec of a trace with all four signal groups, drawn at 900 px. */
  async fourGroups() {
    const { traceOverlay } = await import("/static/js/charts.js");
    const t = Array.from({ length: 200 }, (_, i) => i * 0.01);
    const sig = (kind, unit) => ({ id: kind, name: kind, kind, unit, t, v: t.map((x) => Math.sin(x)) });
    const spec = traceOverlay({
      signals: [sig("position_setpoint", "m"), sig("following_error", "m"), sig("velocity_setpoint", "m/s"),
        sig("iq", "A"), sig("load", "%"), sig("torque_setpoint", "N*m")],
    });
    const div = document.createElement("div");
    div.id = "four-groups";
    div.style.width = "900px";
    document.getElementById("view").prepend(div);
    await window.Plotly.newPlot(div, spec.data, spec.layout);
    return div.layout.yaxis4.title.text;
  },
};

// WebGL contexts created in this page and its same-origin frames (viser's iframe).
(() => {
  const orig = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function getContext(kind, ...rest) {
    const ctx = orig.call(this, kind, ...rest);
    if (ctx && /webgl/.test(kind) && !this.__counted) {
      this.__counted = true;
      try { window.top.__webgl = (window.top.__webgl || 0) + 1; } catch (e) { /* another origin */ }
    }
    return ctx;
  };
})();
