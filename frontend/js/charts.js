// Chart builders: pure functions from API JSON to Plotly {data, layout} specs.
// The API speaks SI; charts show shop-floor units, and every axis says which.
import { kindLabel, unitLabel } from "./format.js";

const DISPLAY = {
  m: { scale: 1e3, unit: "mm" },
  "m/s": { scale: 6e4, unit: "mm/min" },
  rad: { scale: 180 / Math.PI, unit: "deg" },
  "rad/s": { scale: 60 / (2 * Math.PI), unit: "rpm" },
};
const SMALL = { m: { scale: 1e6, unit: "µm" }, rad: { scale: 3600 * 180 / Math.PI, unit: "arcsec" } };

/** {scale, unit} to show an SI unit; `small` for errors and residuals. */
export function displayUnit(unit, small = false) {
  return (small && SMALL[unit]) || DISPLAY[unit] || { scale: 1, unit: unit || "1" };
}

const scaled = (v, s) => (s === 1 ? v : v.map((x) => (x === null ? null : x * s)));
// WebGL for long series, SVG for short ones (crisper, and tests can see the SVG points).
const lineType = (n) => (n > 6000 ? "scattergl" : "scatter");
const baseLayout = (extra = {}) => ({
  margin: { l: 70, r: 20, t: 30, b: 45 },
  legend: { orientation: "h", y: -0.2 },
  hovermode: "x unified",
  ...extra,
});
/**
 * A stacked panel's y title at 12 px: "residual (A)" in one line; a longer one (over ~18
 * characters, ~130 px) with its unit on a second line, as a panel is only ~150 px tall.
 */
const axisTitle = (what, unit) => ({ text: `${what}${`${what} (${unit})`.length > 18 ? "<br>" : " "}(${unit})`, font: { size: 12 } });
const empty = (text) => [{ text, showarrow: false, xref: "paper", yref: "paper", x: 0.5, y: 0.5 }];

/** Uploads over time, one row per machine/axis, marker area ~ file size. */
export function uploadsTimeline(uploads) {
  const groups = new Map();
  for (const u of uploads) {
    if (!groups.has(u.kind)) groups.set(u.kind, []);
    groups.get(u.kind).push(u);
  }
  const data = [...groups.entries()].map(([kind, items]) => ({
    type: "scatter",
    mode: "markers",
    name: kindLabel(kind),
    x: items.map((u) => u.recorded_at || u.received_at),
    y: items.map((u) => `${u.machine} ${u.axis ?? "–"}`),
    text: items.map((u) => `${u.original_filename}${u.is_demo ? " (demo data)" : ""}`),
    hovertemplate: "%{text}<br>%{x}<extra>%{fullData.name}</extra>",
    marker: {
      size: items.map((u) => 8 + 4 * Math.log10(1 + u.size_bytes / 1e4)),
      symbol: items.map((u) => (u.is_demo ? "diamond-open" : "circle")),
    },
  }));
  const layout = {
    margin: { l: 90, r: 20, t: 10, b: 40 },
    xaxis: { type: "date", title: { text: "recorded (or received) at" } },
    yaxis: { type: "category", automargin: true, title: { text: "machine, axis" } },
    legend: { orientation: "h", y: -0.25 },
    annotations: data.length ? [] : empty("no uploads yet: upload a trace or an AE capture on the Uploads page"),
  };
  if (!data.length) { layout.xaxis = { visible: false }; layout.yaxis = { visible: false }; } // no made-up dates
  return { data, layout };
}

const TRACE_GROUPS = [
  { title: "position", kinds: ["position_setpoint", "position_actual_1", "position_actual_2"], small: false },
  { title: "deviation", kinds: ["following_error", "control_deviation", "contour_deviation"], small: true },
  { title: "speed", kinds: ["velocity_setpoint", "velocity_actual", "motor_speed"], small: false },
  { title: "current / torque", kinds: ["iq", "torque_setpoint", "load"], small: false },
];
const KIND_LABEL = {
  position_setpoint: "demand", position_actual_1: "measured (motor encoder)", position_actual_2: "measured (scale)",
  following_error: "following error", control_deviation: "control deviation", contour_deviation: "contour deviation",
  velocity_setpoint: "speed demand", velocity_actual: "speed measured", motor_speed: "motor speed",
  iq: "i_q", torque_setpoint: "torque demand", load: "load",
};

/** A recorded trace (GET /uploads/{id}/trace): one stacked panel per signal group. */
export function traceOverlay(trace) {
  const groups = TRACE_GROUPS.map((g) => ({ ...g, signals: trace.signals.filter((s) => g.kinds.includes(s.kind)) }))
    .filter((g) => g.signals.length);
  const other = trace.signals.filter((s) => !TRACE_GROUPS.some((g) => g.kinds.includes(s.kind)));
  if (other.length) groups.push({ title: "other", signals: other, small: false });
  const data = [];
  const layout = baseLayout({ grid: { rows: Math.max(groups.length, 1), columns: 1, pattern: "independent" }, height: Math.max(320, 200 * groups.length) });
  groups.forEach((g, i) => {
    const yaxis = i === 0 ? "y" : `y${i + 1}`;
    const units = new Set();
    for (const s of g.signals) {
      const d = displayUnit(s.unit, g.small);
      units.add(d.unit);
      data.push({
        type: lineType(s.t.length), mode: "lines", name: `${KIND_LABEL[s.kind] || s.name} (${d.unit})`,
        x: s.t, y: scaled(s.v, d.scale), xaxis: i === 0 ? "x" : `x${i + 1}`, yaxis,
        meta: { signal: s.id, unit: d.unit },
      });
    }
    // Two lines, small: a stacked panel is ~150 px tall, "current / torque (%, A, N·m)" in
    // one line is longer and ran into the next panel's title.
    layout[i === 0 ? "yaxis" : `yaxis${i + 1}`] = { title: axisTitle(g.title, [...units].map(unitLabel).join(", ")) };
    layout[i === 0 ? "xaxis" : `xaxis${i + 1}`] = {
      matches: i === 0 ? undefined : "x",
      title: i === groups.length - 1 ? { text: "time (s)" } : undefined,
    };
  });
  if (!data.length) layout.annotations = empty("this upload has no trace signals");
  return { data, layout };
}

const COMPARISON_LABEL = {
  x_L: "load position", x_M: "position (motor side)", e: "following error", v_L: "speed", w_M: "motor speed",
  i_q: "i_q", tau_ref: "torque demand",
};

/**
 * Model vs measured (GET or POST comparison): for each signal a panel with measured, model
 * and demand, and below it the residual; `previous` (optional) adds the earlier model dashed.
 */
export function comparisonOverlay(cmp, previous = null) {
  const units = cmp.metrics?.units || {};
  const names = Object.keys(cmp.signals).filter((k) => cmp.signals[k].measured);
  const data = [];
  const rows = names.length * 2;
  const layout = baseLayout({ grid: { rows: Math.max(rows, 1), columns: 1, pattern: "independent" }, height: Math.max(300, 190 * rows) });
  names.forEach((name, i) => {
    const s = cmp.signals[name];
    const small = name === "e";
    const d = displayUnit(units[name], small);
    const r = displayUnit(units[name], true);
    const top = 2 * i + 1;
    const bottom = 2 * i + 2;
    const ax = (n) => (n === 1 ? "" : String(n));
    const line = (series, label, extra = {}) => ({
      type: lineType(series.t.length), mode: "lines", name: `${COMPARISON_LABEL[name] || name} ${label} (${d.unit})`,
      x: series.t, y: scaled(series.v, d.scale), xaxis: `x${ax(top)}`, yaxis: `y${ax(top)}`, ...extra,
    });
    data.push(line(s.measured, "measured"));
    data.push(line(s.model, "model"));
    if (previous?.signals?.[name]?.model) data.push(line(previous.signals[name].model, "model before", { line: { dash: "dot" } }));
    if (i === 0 && cmp.signals.x_ref?.demand && !small) data.push(line(cmp.signals.x_ref.demand, "demand", { line: { dash: "dash" } }));
    data.push({
      type: lineType(s.residual.t.length), mode: "lines", name: `${COMPARISON_LABEL[name] || name} residual (${r.unit})`,
      x: s.residual.t, y: scaled(s.residual.v, r.scale), xaxis: `x${ax(bottom)}`, yaxis: `y${ax(bottom)}`,
    });
    const limit = cmp.limits?.signals?.[name];
    if (limit && s.residual.t.length) {
      // The alarm rule's limit is on the residual's rms: drawn at +/- that value.
      const ends = [s.residual.t[0], s.residual.t[s.residual.t.length - 1]];
      const y = limit.rms_limit * r.scale;
      const text = `${COMPARISON_LABEL[name] || name} residual rms limit ±${fmt(y)} ${r.unit} (${limit.factor}× reference rms)`;
      for (const sign of [1, -1]) {
        data.push({
          type: "scatter", mode: "lines", name: `${text}${sign > 0 ? "" : " (−)"}`, legendgroup: `limit-${name}`, showlegend: sign > 0,
          x: ends, y: [sign * y, sign * y], xaxis: `x${ax(bottom)}`, yaxis: `y${ax(bottom)}`,
          line: { dash: "dash", color: "#b42318", width: 1.5 }, hoverinfo: "name", meta: { limit: name, unit: r.unit },
        });
      }
    } else if (cmp.limits?.why && cmp.limits.rule?.signal === name) {
      layout.annotations = [...(layout.annotations || []), {
        xref: `x${ax(bottom)} domain`, yref: `y${ax(bottom)} domain`, x: 1, y: 1, xanchor: "right", yanchor: "bottom",
        showarrow: false, font: { size: 11, color: "#68737d" }, text: `no residual limit: ${cmp.limits.why}`,
      }];
    }
    if (previous?.signals?.[name]?.residual) {
      const p = previous.signals[name].residual;
      data.push({
        type: lineType(p.t.length), mode: "lines", name: `${COMPARISON_LABEL[name] || name} residual before (${r.unit})`,
        x: p.t, y: scaled(p.v, r.scale), xaxis: `x${ax(bottom)}`, yaxis: `y${ax(bottom)}`, line: { dash: "dot" },
      });
    }
    layout[`yaxis${ax(top)}`] = { title: axisTitle(COMPARISON_LABEL[name] || name, d.unit) };
    layout[`yaxis${ax(bottom)}`] = { title: axisTitle("residual", r.unit) };
    layout[`xaxis${ax(top)}`] = { matches: top === 1 ? undefined : "x" };
    layout[`xaxis${ax(bottom)}`] = { matches: "x", title: bottom === rows ? { text: "time (s)" } : undefined };
  });
  if (!data.length) layout.annotations = empty("no comparison signals");
  return { data, layout };
}

const fmt = (v) => (Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3));

/**
 * The points of a parameter's history: each set holding `name`, at the time its trace was
 * recorded (the drift belongs to the machine's time, not to when the job ran); sets without
 * a recorded trace (saved by a user, or a trace of unknown time) apart, at their save time.
 */
export function historyPoints(params, name) {
  const sets = params.sets.filter((s) => s.values && name in s.values);
  return { recorded: sets.filter((s) => s.recorded_at), other: sets.filter((s) => !s.recorded_at) };
}

/** A parameter's history over calibrations (GET /axes/.../parameters) with its 95 % interval. */
export function parameterHistory(params, name) {
  const { recorded, other } = historyPoints(params, name);
  const unit = params.preset[name]?.unit || "";
  const label = `${name} (${unitLabel(unit)})`;
  const errorBars = (sets) => {
    const ci = sets.map((s) => s.ci95?.[name]);
    if (!ci.some((c) => Array.isArray(c))) return undefined;
    return { type: "data", symmetric: false, array: sets.map((s, i) => (Array.isArray(ci[i]) ? ci[i][1] - s.values[name] : 0)),
      arrayminus: sets.map((s, i) => (Array.isArray(ci[i]) ? s.values[name] - ci[i][0] : 0)) };
  };
  const data = [];
  if (recorded.length) {
    data.push({
      type: "scatter", mode: "lines+markers", name: `${label}, at the trace's recording time`,
      x: recorded.map((s) => s.recorded_at), y: recorded.map((s) => s.values[name]),
      text: recorded.map((s) => `${s.name} (${s.source}, upload #${s.upload_id})`), error_y: errorBars(recorded),
    });
  }
  if (other.length) {
    data.push({
      type: "scatter", mode: "markers", name: `${label}, saved set without a trace (at its save time)`,
      x: other.map((s) => s.created_at), y: other.map((s) => s.values[name]), marker: { symbol: "square-open", size: 9 },
      text: other.map((s) => `${s.name} (${s.source})`), error_y: errorBars(other),
    });
  }
  const preset = params.preset[name]?.value;
  if (!data.length) {
    // No points: no date axis spanning a made-up year, only the message.
    return { data, layout: baseLayout({ xaxis: { visible: false }, yaxis: { visible: false }, annotations: empty(`no parameter set holds ${name} yet`) }) };
  }
  const layout = baseLayout({
    hovermode: "closest",
    xaxis: { type: "date", title: { text: "trace recorded at" } },
    yaxis: { title: { text: label } },
    shapes: preset === undefined ? [] : [{ type: "line", xref: "paper", x0: 0, x1: 1, y0: preset, y1: preset, line: { dash: "dash", color: "#68737d" } }],
  });
  return { data, layout };
}

/** POST /simulate columns: demand and model position, following error, current. */
export function simulationChart(sim, previous = null) {
  // The coupled gantry ("Y") answers with Y1_/Y2_ prefixed columns: chart the master.
  const c = stripPrefix(sim.columns, "Y1_");
  const t = c.t_s || [];
  const posKey = c.x_mm ? "mm" : "deg";
  const pick = (prefix) => Object.keys(c).find((k) => k.startsWith(prefix));
  const xRef = pick("x_ref_");
  const x = c.x_mm ? "x_mm" : pick("x_deg") || pick("x_");
  const err = pick("following_error_");
  const iq = pick("i_q_");
  const data = [];
  const unitOf = (k) => k.split("_").pop().replace("um", "µm");
  const add = (k, name, axis, extra = {}) => {
    if (k && c[k]) data.push({ type: lineType(t.length), mode: "lines", name: `${name} (${unitOf(k)})`, x: t, y: c[k], xaxis: axis === 1 ? "x" : `x${axis}`, yaxis: axis === 1 ? "y" : `y${axis}`, ...extra });
  };
  add(xRef, "demand", 1, { line: { dash: "dash" } });
  add(x, "model", 1);
  add(err, "following error", 2);
  if (previous?.columns?.[err]) data.push({ type: lineType(t.length), mode: "lines", name: "following error before", x: previous.columns.t_s, y: previous.columns[err], xaxis: "x2", yaxis: "y2", line: { dash: "dot" } });
  add(iq, "i_q", 3);
  const layout = baseLayout({
    grid: { rows: 3, columns: 1, pattern: "independent" }, height: 560,
    yaxis: { title: axisTitle("position", posKey) },
    yaxis2: { title: err ? axisTitle("following error", unitOf(err)) : { text: "following error" } },
    yaxis3: { title: axisTitle("i_q", "A") },
    xaxis2: { matches: "x" }, xaxis3: { matches: "x", title: { text: "time (s)" } },
  });
  return { data, layout };
}

function stripPrefix(columns, prefix) {
  if (!Object.keys(columns).some((k) => k.startsWith(prefix))) return columns;
  const out = { t_s: columns.t_s };
  for (const [k, v] of Object.entries(columns)) if (k.startsWith(prefix)) out[k.slice(prefix.length)] = v;
  return out;
}

/** AE waveform (GET /uploads/{id}/waveform): raw, band-passed and envelope, mV over ms. */
export function waveformChart(wf) {
  const series = [["raw", wf.raw], ["filtered", wf.filtered], ["envelope", wf.envelope]].filter(([, s]) => s && s.t);
  const data = series.map(([name, s]) => ({
    type: lineType(s.t.length), mode: "lines", name: `${name} (mV)`, x: s.t.map((t) => t * 1e3), y: s.v.map((v) => v * 1e3),
    line: name === "envelope" ? { width: 2 } : { width: 1 },
  }));
  const band = wf.band_hz ? ` — band-pass ${wf.band_hz[0] / 1e3}-${wf.band_hz[1] / 1e3} kHz` : "";
  return { data, layout: baseLayout({ xaxis: { title: { text: `time from trigger (ms), fs ${wf.fs_hz / 1e6} MHz${band}` } }, yaxis: { title: { text: "voltage (mV)" } } }) };
}

/** AE spectrum (GET /uploads/{id}/spectrum) with the band energies as bars on a second axis. */
export function spectrumChart(sp) {
  const data = [{ type: lineType(sp.f_hz.length), mode: "lines", name: "amplitude (V)", x: sp.f_hz.map((f) => f / 1e3), y: sp.amplitude }];
  if (sp.bands?.length) {
    data.push({
      type: "bar", name: "band energy (V² s)", yaxis: "y2", opacity: 0.35,
      x: sp.bands.map((b) => (b.f_lo_hz + b.f_hi_hz) / 2e3), y: sp.bands.map((b) => b.energy),
      width: sp.bands.map((b) => (b.f_hi_hz - b.f_lo_hz) / 1e3),
    });
  }
  // The right axis carries log tick labels ("10µ") and its title: room for both, and
  // automargin grows it further when the labels are wider.
  return { data, layout: baseLayout({
    hovermode: "closest", margin: { l: 70, r: 80, t: 30, b: 45 },
    xaxis: { title: { text: "frequency (kHz)" } }, yaxis: { title: { text: "amplitude (V)" }, automargin: true },
    yaxis2: { title: { text: "band energy (V² s)" }, overlaying: "y", side: "right", type: "log", automargin: true, exponentformat: "power" },
  }) };
}

/** RMS/energy trend (GET .../trends) with the baseline, its uncertainty and the x2/x3/x5 bands. */
export function trendChart(trend, feature = "rms", unit = "V") {
  const pts = trend.points || [];
  const data = [{
    type: "scatter", mode: "markers", name: `${feature} (${unit})`,
    x: pts.map((p) => p.time), y: pts.map((p) => p.value),
    text: pts.map((p) => `upload ${p.upload_id}, record ${p.record}, feed ${Math.round(p.feed_mm_min)} mm/min${p.cls ? `, ${p.cls}` : ""}${p.p_exceed ? `, P(>5x) ${(100 * (p.p_exceed["5x"] ?? 0)).toFixed(1)} %` : ""}${p.spike ? ", EM spike (excluded)" : ""}`),
    hovertemplate: "%{y:.4g}<br>%{text}<extra></extra>",
    marker: { size: 9, symbol: pts.map((p) => (p.spike ? "x" : "circle")), color: pts.map((p) => CLASS_COLOURS[p.cls] || "#0b6bcb") },
  }];
  const shapes = [];
  const annotations = [];
  const colours = { "2x": "#d4a72c", "3x": "#e16f24", "5x": "#b42318" };
  const hline = (y, color, dash, label) => {
    shapes.push({ type: "line", xref: "paper", x0: 0, x1: 1, y0: y, y1: y, line: { color, dash, width: 1.5 } });
    annotations.push({ xref: "paper", x: 1, xanchor: "right", y, yanchor: "bottom", text: label, showarrow: false, font: { color, size: 11 } });
  };
  if (trend.baseline?.value !== undefined && trend.baseline?.value !== null) {
    const b = trend.baseline;
    if (b.u) shapes.push({ type: "rect", xref: "paper", x0: 0, x1: 1, y0: b.value - b.u, y1: b.value + b.u, fillcolor: "rgba(26,127,55,0.12)", line: { width: 0 } });
    hline(b.value, "#1a7f37", "solid", "baseline");
  }
  for (const [k, v] of Object.entries(trend.thresholds || {})) {
    if (v !== null && v !== undefined) hline(v, colours[k] || "#68737d", "dash", `${k} baseline`);
  }
  if (!pts.length) annotations.push(...empty("no trend points yet: upload AE captures of this axis at the baseline feed"));
  else if (pts.length === 1) annotations.push({ xref: "paper", yref: "paper", x: 0.5, y: 0.9, showarrow: false, text: "one capture so far: a trend needs captures at several times" });
  if (pts.length && trend.baseline?.value == null) annotations.push({ xref: "paper", yref: "paper", x: 0.5, y: 1.02, yanchor: "bottom", showarrow: false, text: "no baseline established yet: no x2 / x3 / x5 bands" });
  // One point: a month either side, not an axis of milliseconds around it.
  const t0 = pts.length === 1 ? Date.parse(pts[0].time) : null;
  const range = t0 === null || Number.isNaN(t0) ? undefined : [new Date(t0 - 30 * 864e5).toISOString(), new Date(t0 + 30 * 864e5).toISOString()];
  return { data, layout: baseLayout({ hovermode: "closest", shapes, annotations, xaxis: { type: "date", title: { text: "time" }, range }, yaxis: { title: { text: `${feature} (${unitLabel(unit)})` } } }) };
}

const CLASS_COLOURS = { smooth: "#1a7f37", normal: "#2da44e", elevated: "#d4a72c", high_wear: "#b42318" };

/**
 * AE along the screw (GET /uploads/{id}/ae-position): envelope against the nut position on
 * the stroke when the record's start position `x0_m` is known, else the travel from it.
 */
export function aeAlongScrew(pos, hits = []) {
  const data = [{ type: lineType(pos.x_m.length), mode: "lines", name: "envelope (mV)", x: pos.x_m.map((x) => x * 1e3), y: pos.envelope.map((v) => v * 1e3) }];
  if (hits.length && pos.t?.length) {
    const xs = hits.map((h) => interp(h.arrival_s, pos.t, pos.x_m) * 1e3);
    data.push({ type: "scatter", mode: "markers", name: "hits (mV peak)", x: xs, y: hits.map((h) => h.amplitude_v * 1e3), marker: { symbol: "x", size: 9, color: "#b42318" } });
  }
  const where = pos.x0_m === null || pos.x0_m === undefined
    ? "nut travel from the record start (mm)"
    : `nut position on the stroke (mm), record start ${fmt(pos.x0_m * 1e3)} mm`;
  return { data, layout: baseLayout({ hovermode: "closest", xaxis: { title: { text: `${where}, direction ${pos.direction ?? "?"}, feed ${pos.feed_mm_min ? Math.round(pos.feed_mm_min) : "?"} mm/min` } }, yaxis: { title: { text: "envelope (mV)" } } }) };
}

/** Linear interpolation of y(x) at x0 (xs ascending), held at the ends. */
export function interp(x0, xs, ys) {
  if (!xs.length) return NaN;
  if (x0 <= xs[0]) return ys[0];
  if (x0 >= xs[xs.length - 1]) return ys[ys.length - 1];
  let lo = 0;
  let hi = xs.length - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (xs[mid] <= x0) lo = mid; else hi = mid;
  }
  const f = (x0 - xs[lo]) / (xs[hi] - xs[lo] || 1);
  return ys[lo] + f * (ys[hi] - ys[lo]);
}

/** CSV of a chart's data, one block of columns per trace; text cells made formula-safe. */
export function chartCsv(data) {
  const cols = [];
  for (const tr of data) {
    if (!tr.x || !tr.y) continue;
    cols.push({ head: `${tr.name || "trace"} x`, v: tr.x }, { head: `${tr.name || "trace"} y`, v: tr.y });
  }
  const n = Math.max(0, ...cols.map((c) => c.v.length));
  const lines = [cols.map((c) => csvCell(c.head)).join(",")];
  for (let i = 0; i < n; i += 1) lines.push(cols.map((c) => csvCell(c.v[i])).join(","));
  return lines.join("\r\n") + "\r\n";
}

/** One CSV cell: numbers as numbers; text quoted, and a leading = + - @ tab or CR defused with '. */
export function csvCell(v) {
  if (v === undefined || v === null) return "";
  if (typeof v === "number") return Number.isFinite(v) ? String(v) : "";
  let s = String(v);
  if (/^[=+\-@\t\r]/.test(s)) s = `'${s}`;
  return `"${s.replace(/"/g, '""')}"`;
}
