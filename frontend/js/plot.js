// Drawing Plotly specs into the page: the one place that calls Plotly, with CSV/PNG export
// and zoom re-fetch (server-side downsampling of the visible window).
import { chartCsv } from "./charts.js";
import { urls } from "./api.js";
import { el } from "./dom.js";

let plotlyLoading = null;

/** Load the app-served Plotly bundle once, on the first chart; resolves with window.Plotly. */
export function plotlyReady() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!plotlyLoading) {
    performance.mark("plotly:requested"); // benchmarks/ui_speed.py reads these marks
    plotlyLoading = new Promise((resolve, reject) => {
      const script = el("script", { src: urls.plotly, id: "plotly-script" });
      script.addEventListener("load", () => { performance.mark("plotly:ready"); resolve(window.Plotly); }, { once: true });
      script.addEventListener("error", () => { plotlyLoading = null; reject(new Error("the Plotly bundle did not load")); }, { once: true });
      document.head.append(script);
    });
  }
  return plotlyLoading;
}

/**
 * Start loading Plotly now, without waiting for it: a page with charts calls this before
 * its data requests, so the 4.8 MB bundle downloads (and compiles off the main thread)
 * while the API answers instead of after.
 */
export function preloadPlotly() {
  plotlyReady().catch(() => null); // a failed load is reported by the chart that awaits it
}

const CONFIG = { responsive: true, displaylogo: false, modeBarButtonsToRemove: ["sendDataToCloud"] };

/**
 * A chart block: heading-less container with an export toolbar. Returns {node, draw(spec)}.
 * `label` names the chart for screen readers and export file names.
 */
export function chart(id, label, { height } = {}) {
  const plot = el("div", { id, class: "chart", role: "img", "aria-label": label, style: height ? `height:${height}px` : null });
  let current = null;
  const csv = el("button", { type: "button", class: "small", "aria-label": `Export ${label} as CSV`, onclick: () => current && download(`${slug(label)}.csv`, chartCsv(current.data)) }, "CSV");
  const png = el("button", { type: "button", class: "small", "aria-label": `Export ${label} as PNG`, onclick: () => window.Plotly.downloadImage(plot, { format: "png", filename: slug(label), width: 1400, height: plot.clientHeight || 500 }) }, "PNG");
  const node = el("div", { class: "chart-block" }, el("div", { class: "chart-tools" }, csv, png), plot);
  return {
    node,
    plot,
    async draw(spec) {
      current = spec;
      if (spec.layout.height) plot.style.height = `${spec.layout.height}px`;
      await plotlyReady();
      await window.Plotly.react(plot, spec.data, spec.layout, CONFIG);
      if (!performance.getEntriesByName("chart:first-drawn").length) performance.mark("chart:first-drawn");
    },
    /** Call `fetchWindow(tMin, tMax)` (null, null on reset) after a zoom on the x axis. */
    onZoom(fetchWindow) {
      plot.on("plotly_relayout", async (ev) => {
        const keys = Object.keys(ev);
        if (keys.some((k) => /^xaxis\d*\.autorange$/.test(k))) {
          await fetchWindow(null, null);
          return;
        }
        const lo = keys.find((k) => /^xaxis\d*\.range\[0\]$/.test(k));
        const hi = keys.find((k) => /^xaxis\d*\.range\[1\]$/.test(k));
        if (lo && hi) await fetchWindow(ev[lo], ev[hi]);
      });
    },
  };
}

export function purge(root) {
  if (!window.Plotly) return;
  for (const node of root.querySelectorAll(".js-plotly-plot")) window.Plotly.purge(node);
}

function slug(s) {
  return s.toLowerCase().replace(/[^a-z0-9]+/g, "-").replace(/^-|-$/g, "") || "chart";
}

function download(name, text) {
  const url = URL.createObjectURL(new Blob([text], { type: "text/csv;charset=utf-8" }));
  const a = el("a", { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
