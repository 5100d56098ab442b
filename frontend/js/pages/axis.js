// Axis view: demand / measured / model overlays with residuals, metrics, parameter history,
// Kv and loop settings as the machine has them; the axis's two lives (ISO 3408-5 fatigue
// life and the AE wear forecast), each with its band and what it rests on. A failed or
// refused last upload, or a missing reference model, is said at the top with the action
// that fixes it.
import { api, optional, urls } from "../api.js";
import { comparisonOverlay, displayUnit, historyPoints, parameterHistory, traceOverlay } from "../charts.js";
import { unitLabel } from "../format.js";
import { el, errorNotice, field, notice, num, section, select, table, todo, when } from "../dom.js";
import { chart } from "../plot.js";

const LOOP = ["kv", "K_p_w", "K_i_w", "tau_max", "alpha_c", "f_lp", "ramp_rpm_s", "speed_feedforward", "torque_feedforward", "direct"];
const TRACE_POINTS = 2000;

export async function render(root, ctx) {
  const machines = await api.machines();
  const machine = machines.find((m) => m.name === ctx.path[0]) || machines[0];
  if (!machine) {
    root.append(todo("No machines yet:", "#/machines", "add a machine and its axes", " first."));
    return;
  }
  const axis = machine.axes.find((a) => a.name === ctx.path[1]) || machine.axes.find((a) => a.name === "Y1") || machine.axes[0];
  const [uploads, refusals] = await Promise.all([
    api.uploads({ machine: machine.name, axis: axis.name, limit: 200 }),
    api.refusals({ machine: machine.name, axis: axis.name, limit: 5 }).catch(() => []),
  ]);
  const traces = uploads.filter((u) => u.kind.includes("trace"));
  const uploadId = Number(ctx.query.upload) || traces[0]?.id;
  const shown = uploads.find((u) => u.id === uploadId);
  const problems = el("div", { id: "axis-problems", "aria-live": "polite" }, uploadProblems(axis.name, shown, uploads[0], refusals[0]));

  const axisPick = select(machine.axes.map((a) => [a.name, `${a.name} — ${a.role}`]), axis.name, { id: "axis-select" });
  axisPick.addEventListener("change", () => { window.location.hash = urls.axisView(machine.name, axisPick.value); });
  const tracePick = select(traces.map((u) => [u.id, `#${u.id} ${u.original_filename} (${u.status})`]), uploadId, { id: "trace-select" });
  tracePick.addEventListener("change", () => { window.location.hash = urls.axisView(machine.name, axis.name, tracePick.value); });
  const links = uploadId ? [
    el("a", { href: urls.paramsView(machine.name, axis.name, uploadId) }, "Open in the parameter editor"),
    el("a", { href: `#/3d?upload=${uploadId}` }, "Show in 3D"),
  ] : [];
  const calMsg = el("span", { "aria-live": "polite" });
  const calibrate = uploadId ? el("button", { type: "button", id: "calibrate", onclick: async () => {
    calMsg.replaceChildren("starting…");
    try {
      const job = await api.calibrate(machine.name, axis.name, { upload_id: uploadId, reference: true, name: `reference from upload ${uploadId}` });
      calMsg.replaceChildren(`calibration job #${job.job_id} queued — `, el("a", { href: "#/uploads" }, "see the queue"));
    } catch (e) {
      calMsg.replaceChildren(errorNotice(e, "Calibration"));
    }
  } }, "Calibrate (healthy reference)") : null;
  root.append(el("div", { class: "toolbar" }, el("h2", {}, `${machine.name} ${axis.name}`), field("Axis", axisPick),
    traces.length ? field("Trace", tracePick) : null, ...links, calibrate, calMsg), problems);

  const traceChart = chart("trace-chart", `${axis.name} demand and measured signals`);
  const traceBox = el("div", {}, traceChart.node);
  const cmpChart = chart("comparison-chart", `${axis.name} model versus measured with residuals`);
  const cmpBox = el("div", {}, cmpChart.node);
  const metricsBox = el("div", { id: "metrics" });
  const historyBox = el("div", { id: "parameter-history" });
  const loopBox = el("div", { id: "loop-settings" });
  const lifeBox = el("div", { id: "life-blocks" }, el("p", { class: "muted" }, "Loading…"));
  root.append(
    section("Demand and measured", "trace", traceBox),
    section("Model vs measured, residuals", "comparison", cmpBox),
    section("Metrics", "metrics-section", metricsBox),
    section("Parameter history (calibrations)", "history", historyBox),
    section("Kv and loop settings", "loop", loopBox),
    section("Life: fatigue life and wear forecast", "life", lifeBox),
  );

  const tasks = [];
  if (!uploadId) {
    traceBox.replaceChildren(todo(`No trace of ${axis.name} uploaded yet:`, "#/uploads", `upload a SINUMERIK or CSV trace of ${axis.name}`, " (a run with moves in both directions) to see demand and measured signals here."));
    cmpBox.replaceChildren(notice("The model is compared with a trace: upload one of this axis first."));
    metricsBox.replaceChildren(notice("Metrics (residuals, moves, stops, reversals) appear once a trace of this axis is compared with its model."));
  } else {
    tasks.push(drawTrace(uploadId, traceChart, traceBox));
  }
  if (uploadId && shown?.status === "failed") { // its processing failed: no comparison to fetch
    cmpBox.replaceChildren(notice(`No comparison: processing upload #${uploadId} failed — edit or re-map it (link above) and it is processed again.`));
    metricsBox.replaceChildren(notice("Metrics appear once the trace is processed and compared."));
  } else if (uploadId) {
    tasks.push(drawComparison(uploadId, cmpChart, cmpBox, metricsBox, () => problems.append(noReferenceBanner(axis.name))));
  }
  tasks.push(drawParameters(machine.name, axis.name, historyBox, loopBox));
  tasks.push(drawLife(machine.name, axis, lifeBox));
  await Promise.all(tasks);
}

async function drawTrace(id, ch, box) {
  try {
    const trace = await api.trace(id, { maxPoints: TRACE_POINTS });
    await ch.draw(traceOverlay(trace));
    ch.onZoom(async (tMin, tMax) => {
      const t0 = performance.now();
      const zoomed = await api.trace(id, { maxPoints: TRACE_POINTS, tMin, tMax });
      const spec = traceOverlay(zoomed);
      if (tMin !== null) spec.layout.xaxis = { ...spec.layout.xaxis, range: [tMin, tMax] };
      await ch.draw(spec);
      ch.plot.dataset.refetchMs = String(Math.round(performance.now() - t0));
    });
  } catch (e) {
    box.replaceChildren(errorNotice(e, "Trace"));
  }
}

/**
 * The banner lines for the shown upload and the axis's newest one when they failed, and for a
 * refusal newer than both: what happened, why, and where to fix it. null when all is well.
 */
function uploadProblems(axis, shown, newest, refusal) {
  const lines = [];
  if (refusal && (!newest || new Date(refusal.at) > new Date(newest.received_at))) {
    lines.push(el("p", { class: "refused" }, `The last upload of ${axis} was refused (${when(refusal.at)}, ${refusal.filename || "no file name"}, ${refusal.status_code}): `,
      el("span", { class: "why" }, refusal.message), " — nothing was stored. ", el("a", { href: "#/uploads" }, "Upload it again with the fields it names")));
  }
  for (const u of [shown, newest].filter((x, i, all) => x && x.status === "failed" && all.indexOf(x) === i)) {
    lines.push(el("p", { class: "failed", "data-upload": u.id }, `Upload #${u.id} (${u.original_filename}) failed: `,
      el("span", { class: "why" }, u.error || "no reason given"), " — ", el("a", { href: urls.uploadEdit(u.id) }, `edit or re-map upload #${u.id}`), ", then it is processed again."));
  }
  return lines.length ? el("div", { class: "banner", role: "status" }, ...lines) : null;
}

/** The top banner's line for a trace without reference model: the action is further down. */
function noReferenceBanner(axis) {
  const go = el("button", { type: "button", class: "small", onclick: () => {
    const target = document.getElementById("no-reference");
    target?.scrollIntoView({ block: "center" });
    target?.querySelector("button")?.focus();
  } }, "Identify a reference…");
  return el("div", { class: "banner", role: "status", id: "no-reference-banner" },
    el("p", {}, `${axis} has no reference model yet, so this trace is stored and plotted but not compared. `, go));
}

async function drawComparison(id, ch, box, metricsBox, onNoReference) {
  try {
    const cmp = await api.comparison(id, TRACE_POINTS);
    if (cmp.metrics?.status === "no_reference") {
      onNoReference();
      box.replaceChildren(noReference(cmp.metrics));
      metricsBox.replaceChildren(notice("No metrics until the axis has a reference model."));
      return;
    }
    await ch.draw(comparisonOverlay(cmp));
    metricsBox.replaceChildren(...metricsTables(cmp.metrics, cmp.limits));
  } catch (e) {
    box.replaceChildren(errorNotice(e, "Comparison"));
    metricsBox.replaceChildren(notice("No metrics until the comparison job is done."));
  }
}

/** The comparison of a trace whose axis has no reference model yet: what to do, and the button. */
function noReference(m) {
  const msg = el("span", { "aria-live": "polite" });
  const act = m.action;
  const [machine, axis] = act.path.split("/").slice(-3, -1);
  const button = el("button", { type: "button", id: "identify-reference", onclick: async () => {
    msg.replaceChildren("starting…");
    try {
      const job = await api.calibrate(machine, axis, { ...act.body, name: `reference identified from upload ${act.body.upload_id}` });
      msg.replaceChildren(`identification job #${job.job_id} queued — `, el("a", { href: "#/uploads" }, "see the queue"));
    } catch (e) {
      msg.replaceChildren(errorNotice(e, "Identification"));
    }
  } }, "Identify the reference model from this trace");
  const warn = (m.warnings || []).map((w) => el("p", { class: "muted" }, w));
  return el("div", { id: "no-reference", class: "notice" },
    el("p", {}, `${m.message[0].toUpperCase()}${m.message.slice(1)}. Use a trace of a healthy run with moves in both directions at two feeds.`),
    button, msg, ...warn);
}

/** Residual metrics per signal, then per-move metrics, stops and reversals. */
export function metricsTables(m, limits = null) {
  const out = [];
  const units = m.units || {};
  const per = m.metrics || {};
  const names = Object.keys(per);
  if (names.length) {
    const stats = ["rms", "mean", "std", "max_abs", "p50", "p95", "p99"];
    out.push(el("h3", {}, "Residual (model − measured)"));
    const u = (n) => displayUnit(units[n], true);
    const lim = (n) => limits?.signals?.[n];
    out.push(table([{ label: "signal", value: (n) => n }, { label: "unit", value: (n) => u(n).unit },
      ...stats.map((s) => ({ label: s, value: (n) => num(per[n][s] * u(n).scale) })),
      { label: "measured rms", value: (n) => num(per[n].measured_rms * u(n).scale) },
      { label: "explained", value: (n) => (per[n].explained == null ? "–" : `${(100 * per[n].explained).toFixed(1)} %`) },
      { label: "rms limit", value: (n) => (lim(n) ? `${num(lim(n).rms_limit * u(n).scale)}${per[n].rms > lim(n).rms_limit ? " (exceeded)" : ""}` : "–") }],
    names, { class: "metrics" }));
    if (limits?.why) out.push(el("p", { class: "muted", id: "residual-limit-note" }, `Residual limit: ${limits.why}.`));
    else if (limits?.rule) out.push(el("p", { class: "muted", id: "residual-limit-note" }, `Residual limit: the alarm rule "residual" warns when the rms of the ${limits.rule.signal} residual exceeds ${limits.rule.factor}× its rms in the reference calibration (parameter set #${limits.reference_set_id}).`));
  }
  const mm = m.moves_measured;
  const posUnit = m.kind === "rotary" ? "rad" : "m";
  const d = displayUnit(posUnit);
  const fine = displayUnit(posUnit, true);
  if (mm?.moves?.length) {
    out.push(el("h3", {}, "Moves (measured)"));
    out.push(table([
      { label: "start (s)", value: (r) => num(r.t_start) }, { label: "end (s)", value: (r) => num(r.t_end) },
      { label: `distance (${d.unit})`, value: (r) => num(r.distance * d.scale) },
      { label: "settling time (ms)", value: (r) => num(r.settling_time * 1e3) }, { label: "settled", value: (r) => (r.settled ? "yes" : "no") },
      { label: `overshoot (${fine.unit})`, value: (r) => num(r.overshoot * fine.scale) },
    ], mm.moves, { class: "metrics" }));
    if (mm.stops?.length) {
      out.push(el("h3", {}, "Steady-state error at stops"));
      out.push(table([{ label: "t (s)", value: (r) => num(r.t) }, { label: `position (${d.unit})`, value: (r) => num(r.x * d.scale) }, { label: `error (${fine.unit})`, value: (r) => num(r.error * fine.scale) }], mm.stops, { class: "metrics" }));
    }
    if (mm.reversals?.length) {
      out.push(el("h3", {}, "Reversal error"));
      out.push(table([{ label: "t (s)", value: (r) => num(r.t) }, { label: `error (${fine.unit})`, value: (r) => num(r.error * fine.scale) }, { label: "delay (ms)", value: (r) => num(r.delay * 1e3) }], mm.reversals, { class: "metrics" }));
    }
  }
  const model = m.model === "reduced" ? "identified reduced model" : "full drive model";
  const info = [`axis ${m.axis}`, `duration ${num(m.duration_s)} s`, m.parameter_set_id ? `${model}, parameter set #${m.parameter_set_id}` : "preset parameters"];
  const e = per.e;
  if (e && e.explained != null) info.push(`the model explains ${(100 * e.explained).toFixed(1)} % of the following error${m.e_derived ? " (setpoint − actual position)" : ""}`);
  for (const w of m.warnings || []) info.push(w);
  out.unshift(el("p", { class: "muted" }, info.join(" · ")));
  return out;
}

async function drawParameters(machine, axis, historyBox, loopBox) {
  let params;
  try {
    params = await api.parameters(machine, axis);
  } catch (e) {
    historyBox.replaceChildren(errorNotice(e, "Parameters"));
    loopBox.replaceChildren(errorNotice(e, "Loop settings"));
    return;
  }
  const p = params.preset;
  loopBox.replaceChildren(table([
    { label: "setting", value: (k) => k }, { label: "value", value: (k) => (k === "kv" ? `${num(p[k].value)} 1/s = ${num(p[k].value / 16.6667)} (m/min)/mm` : num(p[k].value)) },
    { label: "unit", value: (k) => p[k].unit }, { label: "meaning", value: (k) => p[k].description },
  ], LOOP.filter((k) => k in p), { class: "metrics" }));
  const names = Object.keys(p);
  const fitted = [...new Set(params.sets.flatMap((s) => Object.keys(s.values || {})))];
  const initial = fitted.includes("F_c") ? "F_c" : fitted[0] || "F_c";
  const pick = select(names.map((n) => [n, `${n} (${unitLabel(p[n].unit)})`]), initial, { id: "history-parameter" });
  const ch = chart("history-chart", `${axis} parameter history`, { height: 280 });
  const empty = el("div", { id: "history-empty" });
  const show = async (name) => {
    const { recorded, other } = historyPoints(params, name);
    const none = !recorded.length && !other.length;
    ch.node.hidden = none;
    empty.replaceChildren(none ? historyEmpty(axis, name, fitted, p[name]) : "");
    if (!none) await ch.draw(parameterHistory(params, name));
  };
  pick.addEventListener("change", () => show(pick.value));
  historyBox.replaceChildren(field("Parameter", pick), empty, ch.node,
    params.sets.length ? table([
      { label: "#", value: (s) => s.id }, { label: "name", value: (s) => s.name }, { label: "source", value: (s) => s.source },
      { label: "reference", value: (s) => (s.is_reference ? "yes" : "") }, { label: "from upload", value: (s) => s.upload_id ?? "–" },
      { label: "trace recorded", value: (s) => when(s.recorded_at) },
      { label: "model", value: (s) => s.model_version }, { label: "created", value: (s) => when(s.created_at) },
    ], params.sets, { class: "metrics", id: "parameter-sets" }) : null);
  await show(initial);
}

/** The history's empty state: why there is no point, and what gives one. */
function historyEmpty(axis, name, fitted, preset) {
  const value = preset ? ` Its preset value is ${num(preset.value)} ${unitLabel(preset.unit)}.` : "";
  if (fitted.length) {
    return notice(`No parameter set holds ${name}: the calibrations of ${axis} fit ${fitted.join(", ")}. Pick one of those, or save a set with ${name} in the parameter editor.${value}`);
  }
  return el("p", { class: "notice muted", role: "status" }, `No calibration of ${axis} yet, so ${name} has no history.${value} `,
    "Open a trace of a healthy run above and press “Calibrate (healthy reference)”; calibrations of later traces then show how the parameters drift, each at the time its trace was recorded. ",
    el("a", { href: "#/uploads" }, "Upload a trace"), " if there is none.");
}

// -- Life: two named quantities, never merged (issue 15) ------------------------------------
// Fatigue life (ISO 3408-5): L_h in operating hours at the recorded duty, and the share of it
// used. Wear forecast: calendar time from now until the AE trend reaches the 5x class.

/** What each life means, in the words the overview's legend and the axis view use. */
export const FATIGUE_MEANS = "the operating hours that 90 % of such ballscrews reach at the recorded load before the first fatigue spalling (the L10 rating life); the share shown is what the recorded duty has used of it. Wear does not enter it.";
export const WEAR_MEANS = "the calendar time until the nut's AE trend reaches 5x its healthy baseline (the \"high wear\" class), forecast from the AE captures: the date to plan the ballscrew inspection on. Wear usually ends a ballscrew long before fatigue does.";

/** A share of the rating life in percent at its precision: "< 0.001 %" below that. */
export function lifePercent(fraction) {
  if (fraction === null || fraction === undefined) return "–";
  const p = 100 * fraction;
  if (p === 0) return "0 %";
  if (p < 0.001) return "< 0.001 %";
  return `${Number(p.toPrecision(3)).toLocaleString("en-US")} %`;
}

/** Hours to 3 significant digits, grouped ("13,400,000 h"); with days beside when `days`. */
export function lifeHours(h, { days = false } = {}) {
  if (h === null || h === undefined) return "–";
  if (h === 0) return "0 h";
  if (h < 0.01) return "< 0.01 h";
  const text = `${Number(h.toPrecision(3)).toLocaleString("en-US")} h`;
  return days && h >= 48 ? `${text} (${Math.round(h / 24)} d)` : text;
}

/** A traced time given in hours, in s, min or h as fits ("16 s"). */
function lifeSpan(h) {
  if (h === null || h === undefined) return "–";
  const s = 3600 * h;
  if (s < 120) return `${Number(s.toPrecision(2))} s`;
  if (s < 7200) return `${Number((s / 60).toPrecision(2))} min`;
  return lifeHours(h);
}

/** A load factor f_w (Table 8-3 gives two decimals: 1.0-1.2, 1.2-1.5, 1.5-2.5). */
const fw = (v) => (v === null || v === undefined ? "–" : v.toFixed(2));

/** The UTC calendar day of an ISO time, "2026-12-08". */
export const lifeDay = (iso) => (iso ? new Date(iso).toISOString().slice(0, 10) : "–");

const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

function hoursBand(band) {
  if (!band) return "";
  return `${lifeHours(band[0])} – ${band[1] === null ? "no upper end" : lifeHours(band[1])}`;
}

function dayBand(band) {
  if (!band) return "";
  return `${band[0] ? lifeDay(band[0]) : "open"} – ${band[1] ? lifeDay(band[1]) : "open"}`;
}

/** Years of running around the clock for a life in hours, from two years on ("≈ 1,530 years"). */
function lifeYears(h) {
  const years = h / (24 * 365.25);
  return h === null || h === undefined || years < 2 ? "" : `≈ ${Number(years.toPrecision(3)).toLocaleString("en-US")} years at 24 h a day`;
}

/** The overview's fatigue-life cell: consumed share of L_h, and on what it rests. */
export function fatigueSummary(f) {
  if (!f) return "–";
  if (f.status === "not_applicable") return el("span", { class: "muted", title: f.basis }, "n/a (no ballscrew)");
  if (f.status === "no_duty") return el("span", { class: "muted" }, "no duty yet: ", el("a", { href: "#/uploads" }, "upload a trace"));
  const life = f.L_h === null ? "no load recorded" : `${lifePercent(f.consumed_fraction)} of L_h ${lifeHours(f.L_h)} used`;
  const years = f.L_h === null ? "" : lifeYears(f.L_h);
  return el("span", { class: "life-fatigue", title: f.basis }, life, years ? el("br") : null, years ? el("span", { class: "small" }, `(L_h ${years})`) : null,
    el("br"), el("span", { class: "muted small" }, `from ${plural(f.records, "duty record")}`));
}

/** The overview's wear-forecast cell: RUL and the day of 5x, or overdue, and its basis. */
export function wearSummary(w) {
  if (!w) return "–";
  const from = el("span", { class: "muted small" }, `from ${plural(w.captures, "AE capture")}`);
  const x = `${w.threshold}x`;
  if (w.status === "ahead") {
    return el("span", { class: "life-wear", title: w.basis }, `wear RUL ${lifeHours(w.rul_h, { days: true })} left (band ${hoursBand(w.rul_band_h)})`, el("br"),
      `${x} on ${lifeDay(w.crossing_date)}`, el("br"), from);
  }
  if (w.status === "overdue") {
    return el("span", { class: "life-wear", title: w.basis }, el("span", { class: "warn-text" }, `overdue: ${x} forecast for ${lifeDay(w.crossing_date)}`), el("br"), from);
  }
  if (w.status === "no_upward_trend") return el("span", { class: "muted", title: w.basis }, `no rise toward ${x}`, el("br"), from);
  return el("span", { class: "muted", title: w.basis }, `needs 3 AE captures (has ${w.captures}): `, el("a", { href: "#/uploads" }, "upload captures"));
}

async function drawLife(machine, axis, box) {
  let h;
  try {
    h = await optional(api.axisHealth(machine, axis.name));
  } catch (e) {
    box.replaceChildren(errorNotice(e, "Life"));
    return;
  }
  if (!h?.life) {
    box.replaceChildren(notice("Life: not available yet (the health API answered 404)."));
    return;
  }
  box.replaceChildren(fatigueBlock(h.life.fatigue, machine, axis), wearBlock(h.life.wear_forecast, axis));
}

/** What a life's numbers rest on, as a sentence. */
const basis = (text) => el("p", { class: "muted basis" }, `${text[0].toUpperCase()}${text.slice(1)}.`);

function rows(pairs) {
  return el("table", { class: "metrics life-values" }, el("tbody", {}, pairs.filter(Boolean).map(([k, v]) => el("tr", {}, el("th", { scope: "row" }, k), el("td", {}, v)))));
}

function fatigueBlock(f, machine, axis) {
  const box = el("div", { id: "life-fatigue", "data-status": f.status }, el("h3", {}, "Fatigue life (ISO 3408-5, L10 rating life)"),
    el("p", { class: "means" }, `What it is: ${FATIGUE_MEANS}`));
  if (f.status === "not_applicable") {
    box.append(notice(`${axis.name} is a rotary axis: it has no ballscrew nut, so there is no ISO 3408-5 fatigue life to count.`));
    return box;
  }
  if (f.status === "no_duty") {
    box.append(el("p", { class: "notice muted", role: "status" }, `No duty recorded for ${axis.name} yet. `, el("a", { href: "#/uploads" }, "Upload a trace of this axis"),
      ": the model replays it and gives the axial nut force and nut speed the fatigue life is spent on, at the f_w of the AE class valid at the trace's time."));
    return box;
  }
  box.append(basis(f.basis));
  const band = f.consumed_band && f.consumed_band[1] >= 1e-5 ? ` (band ${lifePercent(f.consumed_band[0])} – ${lifePercent(f.consumed_band[1])})` : "";
  const lh = f.L_h === null ? "no load recorded: the traced moves carried no axial force" : `${lifeHours(f.L_h)} of operating at the recorded duty${f.L_h_band ? ` (band ${hoursBand(f.L_h_band)})` : ""}${lifeYears(f.L_h) ? ` — ${lifeYears(f.L_h)}` : ""}`;
  box.append(rows([
    ["Life consumed", `${lifePercent(f.consumed_fraction)} of the rating life${band}`],
    ["Basic life L_h", lh],
    ["Recorded duty", `F_m ${num(f.F_m_N, 3)} N, n_m ${num(f.n_m_rpm, 3)} rpm, ${lifeSpan(f.recorded_hours)} traced in ${plural(f.records, "record")} (${lifeDay(f.first_record)} – ${lifeDay(f.last_record)})`],
    ["Life load factor f_w", `${fw(f.f_w_m)} equivalent over the records, each at the AE class of its time; ${fw(f.f_w_now)} now (new duty is spent at this)`],
    ["Nut", `${f.nut}, C_a ${num(f.C_a_N / 1000, 3)} kN (${f.C_a_source}); a_1 = ${f.a_1} (90 % reliability)`],
  ]));
  box.append(el("h4", {}, `Duty records, newest first (${f.history.length} of ${f.records})`), table([
    { label: "upload", value: (r) => el("a", { href: urls.axisView(machine, axis.name, r.upload_id) }, `#${r.upload_id}`) },
    { label: "recorded", value: (r) => when(r.start) },
    { label: "duration (s)", value: (r) => num(r.duration_s, 3) },
    { label: "F_m (N)", value: (r) => num(r.F_m_N, 3) },
    { label: "f_w", value: (r) => fw(r.f_w) },
    { label: "f_w from", value: (r) => (r.f_w_from ? `AE class of ${lifeDay(r.f_w_from)}` : "no AE class yet (1.0)") },
    { label: "consumed", value: (r) => lifePercent(r.consumed_fraction) },
  ], [...f.history].reverse(), { class: "metrics", id: "duty-records" }));
  return box;
}

function wearBlock(w, axis) {
  const box = el("div", { id: "life-wear", "data-status": w.status }, el("h3", {}, `Wear forecast (AE trend to ${w.threshold}x)`),
    el("p", { class: "means" }, `What it is: ${WEAR_MEANS.replace("5x", `${w.threshold}x`)}`));
  const x = `${w.threshold}x`;
  if (w.status !== "too_few_captures") box.append(basis(w.basis));
  if (w.status === "ahead") {
    box.append(rows([
      ["Remaining useful life (wear)", `${lifeHours(w.rul_h, { days: true })} from now (band ${hoursBand(w.rul_band_h)})`],
      [`${x} reached`, `on ${lifeDay(w.crossing_date)} (band ${dayBand(w.crossing_band)})`],
      ["Counted from", `now, ${when(w.now)}; last capture ${lifeDay(w.last_capture)}`],
    ]));
  } else if (w.status === "overdue") {
    box.append(el("p", { class: "notice warn", role: "status" }, `Overdue: the AE trend reached ${x} on ${lifeDay(w.crossing_date)}, ${lifeHours(w.overdue_h, { days: true })} ago (band ${dayBand(w.crossing_band)}). `,
      `The last capture is from ${lifeDay(w.last_capture)}: take a new AE capture of ${axis.name} to confirm, and plan the ballscrew inspection.`));
  } else if (w.status === "no_upward_trend") {
    box.append(notice(`The AE load factor does not rise over these ${plural(w.captures, "capture")}: no crossing of ${x} is forecast. Keep taking captures at the baseline feed.`));
  } else {
    box.append(el("p", { class: "notice muted", role: "status" }, `${plural(w.captures, "assessed AE capture")} of ${axis.name}; the trend needs 3 at distinct times. `,
      el("a", { href: "#/uploads" }, "Upload AE captures of this axis"), " (and set a baseline from healthy ones) to get a forecast."));
  }
  return box;
}
