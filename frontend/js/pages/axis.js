// Axis view: demand / measured / model overlays with residuals, metrics, parameter history,
// Kv and loop settings as the machine has them. A failed or refused last upload, or a
// missing reference model, is said at the top with the action that fixes it.
import { api, optional, urls } from "../api.js";
import { comparisonOverlay, displayUnit, parameterHistory, traceOverlay } from "../charts.js";
import { el, errorNotice, field, notice, num, section, select, table, when } from "../dom.js";
import { chart } from "../plot.js";

const LOOP = ["kv", "K_p_w", "K_i_w", "tau_max", "alpha_c", "f_lp", "ramp_rpm_s", "speed_feedforward", "torque_feedforward", "direct"];
const TRACE_POINTS = 2000;

export async function render(root, ctx) {
  const machines = await api.machines();
  const machine = machines.find((m) => m.name === ctx.path[0]) || machines[0];
  if (!machine) {
    root.append(notice("No machines yet."));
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
  root.append(
    section("Demand and measured", "trace", traceBox),
    section("Model vs measured, residuals", "comparison", cmpBox),
    section("Metrics", "metrics-section", metricsBox),
    section("Parameter history (calibrations)", "history", historyBox),
    section("Kv and loop settings", "loop", loopBox),
  );

  const tasks = [];
  if (!uploadId) {
    traceBox.replaceChildren(notice(`No trace of ${axis.name} uploaded yet.`));
    cmpBox.replaceChildren(notice("No comparison without a trace."));
    metricsBox.replaceChildren(notice("No metrics yet."));
  } else {
    tasks.push(drawTrace(uploadId, traceChart, traceBox));
  }
  if (uploadId && shown?.status === "failed") { // its processing failed: no comparison to fetch
    cmpBox.replaceChildren(notice(`No comparison: processing upload #${uploadId} failed (see above).`));
    metricsBox.replaceChildren(notice("No metrics yet."));
  } else if (uploadId) {
    tasks.push(drawComparison(uploadId, cmpChart, cmpBox, metricsBox, () => problems.append(noReferenceBanner(axis.name))));
  }
  tasks.push(drawParameters(machine.name, axis.name, historyBox, loopBox));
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
  const pick = select(names.map((n) => [n, `${n} (${p[n].unit})`]), initial, { id: "history-parameter" });
  const ch = chart("history-chart", `${axis} parameter history`, { height: 280 });
  pick.addEventListener("change", () => ch.draw(parameterHistory(params, pick.value)));
  historyBox.replaceChildren(field("Parameter", pick), ch.node,
    params.sets.length ? table([
      { label: "#", value: (s) => s.id }, { label: "name", value: (s) => s.name }, { label: "source", value: (s) => s.source },
      { label: "reference", value: (s) => (s.is_reference ? "yes" : "") }, { label: "from upload", value: (s) => s.upload_id ?? "–" },
      { label: "model", value: (s) => s.model_version }, { label: "created", value: (s) => when(s.created_at) },
    ], params.sets, { class: "metrics", id: "parameter-sets" }) : notice("No calibrated or saved parameter sets yet: the preset is shown as the dashed line."));
  await ch.draw(parameterHistory(params, initial));
}
