// Parameter editor (the ControlDesk role): edit model / controller parameters, re-run the
// comparison or a simulation, see the overlay update, save and load named sets, diff two sets.
import { api, optional, urls } from "../api.js";
import { comparisonOverlay, simulationChart } from "../charts.js";
import { el, errorNotice, field, notice, num, section, select, todo } from "../dom.js";
import { chart } from "../plot.js";
import { readExact, setExact, unitLabel } from "../format.js";

export async function render(root, ctx) {
  const machines = await api.machines();
  const machine = machines.find((m) => m.name === ctx.path[0]) || machines[0];
  if (!machine) { root.append(todo("No machines yet:", "#/machines", "add a machine and its axes", " to edit their model parameters.")); return; }
  const axis = machine.axes.find((a) => a.name === ctx.path[1]) || machine.axes.find((a) => a.name === "Y1") || machine.axes[0];
  const [params, uploads] = await Promise.all([api.parameters(machine.name, axis.name), api.uploads({ machine: machine.name, axis: axis.name, limit: 200 })]);
  const traces = uploads.filter((u) => u.kind.includes("trace"));
  const uploadId = Number(ctx.query.upload) || traces[0]?.id;
  const preset = params.preset;
  const names = Object.keys(preset);
  const sets = [{ id: "preset", name: "preset (machine data)", values: Object.fromEntries(names.map((n) => [n, preset[n].value])) }, ...params.sets];
  const setOptions = () => sets.map((s) => [s.id, s.id === "preset" ? s.name : `#${s.id} ${s.name}${s.is_reference ? " (reference)" : ""}`]);

  // header
  const axisPick = select(machine.axes.map((a) => [a.name, a.name]), axis.name, { id: "params-axis" });
  axisPick.addEventListener("change", () => { window.location.hash = urls.paramsView(machine.name, axisPick.value); });
  const tracePick = select(traces.map((u) => [u.id, `#${u.id} ${u.original_filename}`]), uploadId, { id: "params-trace" });
  root.append(el("div", { class: "toolbar" }, el("h2", {}, `Parameters of ${machine.name} ${axis.name}`), field("Axis", axisPick),
    traces.length ? field("Trace to compare against", tracePick) : todo("No trace of this axis yet: simulate below, or", "#/uploads", "upload a trace", " to re-run the comparison against it.")));

  // editor table
  // Start from the axis's reference set when there is one (the server compares against it).
  const reference = params.sets.find((x) => x.is_reference);
  const base = select(setOptions(), reference ? reference.id : "preset", { id: "params-base" });
  const filter = el("input", { id: "params-filter", type: "search", placeholder: "R_s, friction, kv…" });
  const inputs = {};
  const rows = names.map((n) => {
    // Shown at 4 significant digits; the exact value is kept on the input and is what is
    // saved and compared until the user types another number.
    const input = el("input", { type: "number", step: "any", id: `param-${n}`, "aria-label": `${n} (${preset[n].unit})` });
    setExact(input, preset[n].value);
    inputs[n] = input;
    input.addEventListener("input", () => mark(n));
    return el("tr", { "data-param": n }, el("th", { scope: "row" }, el("label", { for: `param-${n}` }, n)), el("td", {}, input), el("td", {}, unitLabel(preset[n].unit)), el("td", { class: "base" }, num(preset[n].value)), el("td", { class: "muted" }, preset[n].description));
  });
  const editor = el("table", { id: "param-table", class: "metrics" }, el("thead", {}, el("tr", {}, ["name", "value", "unit", "base value", "meaning"].map((h) => el("th", { scope: "col" }, h)))), el("tbody", {}, rows));
  // A saved set holds what was fitted or saved; every other parameter is the preset's, as
  // the server builds the model from the set (so an unedited re-run changes nothing).
  const baseValues = () => ({ ...sets[0].values, ...(sets.find((s) => String(s.id) === base.value)?.values || {}) });
  function mark(n) {
    const b = baseValues()[n];
    const v = readExact(inputs[n]);
    inputs[n].closest("tr").classList.toggle("changed", v !== null && b !== undefined && b !== null && Math.abs(v - b) > 1e-12 * Math.max(1, Math.abs(b)));
  }
  function load(setId) {
    const values = sets.find((s) => String(s.id) === String(setId))?.values || {};
    for (const n of names) {
      const v = values[n] ?? preset[n].value;
      setExact(inputs[n], v);
      const cell = inputs[n].closest("tr").querySelector(".base");
      cell.textContent = num(v);
      cell.title = v === null || v === undefined ? "" : `exactly ${v}`;
      mark(n);
    }
  }
  base.addEventListener("change", () => load(base.value));
  load(base.value);
  filter.addEventListener("input", () => {
    const q = filter.value.toLowerCase();
    for (const r of rows) r.hidden = q && !(r.dataset.param.toLowerCase().includes(q) || r.textContent.toLowerCase().includes(q));
  });
  const overrides = () => {
    const b = baseValues();
    const out = {};
    for (const n of names) {
      const v = readExact(inputs[n]);
      if (v === null) continue;
      if (b[n] === undefined || b[n] === null || Math.abs(v - b[n]) > 1e-12 * Math.max(1, Math.abs(b[n]))) out[n] = v;
    }
    return out;
  };
  const values = () => Object.fromEntries(names.filter((n) => inputs[n].value !== "").map((n) => [n, readExact(inputs[n])]));

  // actions
  const msg = el("div", { id: "params-message", "aria-live": "polite" });
  const cmpChart = chart("params-comparison-chart", `${axis.name} comparison with edited parameters`);
  const cmpBox = el("div", { id: "params-comparison" }, cmpChart.node);
  const metricsBox = el("div", { id: "params-metrics" });
  let before = null;
  if (uploadId) {
    before = await optional(api.comparison(uploadId, 2000)).catch(() => null);
    if (before) await cmpChart.draw(comparisonOverlay(before)); else cmpBox.replaceChildren(notice("No stored comparison for this trace yet (its comparison job may still be queued, see Uploads): press “Re-run comparison” to compute one now."), cmpChart.node);
  } else {
    cmpBox.replaceChildren(todo("No trace to compare against:", "#/uploads", "upload a trace of this axis", ", or press “Simulate” to see the edited model move."));
  }
  let last = before;
  const rerun = el("button", { type: "button", id: "rerun", disabled: !uploadId, onclick: async () => {
    msg.replaceChildren(notice("Re-running the comparison…"));
    // From a saved set: only the edits over it. From the preset: every value, because
    // without parameter_set_id the server starts from the axis's reference set.
    const body = base.value === "preset" ? { overrides: values() } : { overrides: overrides(), parameter_set_id: Number(base.value) };
    try {
      const now = await api.compare(Number(tracePick.value || uploadId), body);
      await cmpChart.draw(comparisonOverlay(now, last));
      metricsBox.replaceChildren(residualDiff(last, now));
      const changed = Object.entries(overrides());
      msg.replaceChildren(notice(`Re-run from ${base.selectedOptions[0].textContent} with ${changed.length} changed parameter(s): ${changed.map(([k, v]) => `${k} = ${num(v, 6)}`).join(", ") || "none"}.`));
      last = now;
    } catch (e) {
      msg.replaceChildren(errorNotice(e, "Re-running the comparison"));
    }
  } }, "Re-run comparison");

  const simProfile = select(["trapezoid", "sine", "triangle", "ramp", "step"].map((p) => [p, p]), "trapezoid", { id: "params-sim-profile" });
  const simTarget = el("input", { id: "params-sim-target", type: "number", step: "any", value: axis.kind === "rotary" ? "30" : "200" });
  const simFeed = el("input", { id: "params-sim-feed", type: "number", step: "any", value: "10000" });
  const simDuration = el("input", { id: "params-sim-duration", type: "number", step: "any", value: "3" });
  const simChart = chart("params-sim-chart", `${axis.name} simulation with edited parameters`);
  const simBox = el("div", {}, simChart.node);
  simChart.node.hidden = true;
  let lastSim = null;
  const simulate = el("button", { type: "button", id: "params-simulate", onclick: async () => {
    msg.replaceChildren(notice("Simulating…"));
    const body = { axis: axis.name, profile: simProfile.value, feed_mm_min: Number(simFeed.value), duration_s: Number(simDuration.value), overrides: values(), max_points: 3000 };
    body[axis.kind === "rotary" ? "to_deg" : "to_mm"] = Number(simTarget.value);
    try {
      const sim = await api.simulate(body);
      simChart.node.hidden = false;
      await simChart.draw(simulationChart(sim, lastSim));
      lastSim = sim;
      msg.replaceChildren(notice("Simulation done."));
    } catch (e) {
      msg.replaceChildren(errorNotice(e, "Simulation"));
    }
  } }, "Simulate");

  const saveName = el("input", { id: "set-name", type: "text", maxlength: "120", placeholder: "e.g. after lubrication" });
  const saveRef = el("input", { id: "set-reference", type: "checkbox" });
  const save = el("button", { type: "button", id: "save-set", onclick: async () => {
    if (!saveName.value.trim()) { msg.replaceChildren(notice("Give the set a name first.", "error")); return; }
    try {
      const saved = await api.saveParameters(machine.name, axis.name, { name: saveName.value.trim(), values: values(), reference: saveRef.checked });
      sets.push(saved);
      for (const s of [base, diffA, diffB]) s.replaceChildren(...setOptions().map(([v, t]) => el("option", { value: v }, t)));
      msg.replaceChildren(notice(`Saved as set #${saved.id} "${saved.name}".`));
    } catch (e) {
      msg.replaceChildren(errorNotice(e, "Saving the set"));
    }
  } }, "Save as named set");

  const diffA = select(setOptions(), "preset", { id: "diff-a" });
  const diffB = select(setOptions(), sets[1]?.id ?? "preset", { id: "diff-b" });
  const diffBox = el("div", { id: "diff" });
  const showDiff = () => diffBox.replaceChildren(diffTable(sets.find((s) => String(s.id) === diffA.value), sets.find((s) => String(s.id) === diffB.value), preset));
  diffA.addEventListener("change", showDiff);
  diffB.addEventListener("change", showDiff);

  root.append(
    section("Parameters", "param-editor", el("div", { class: "inline-form" }, field("Start from", base), field("Find", filter)), el("div", { class: "scroll tall" }, editor)),
    section("Re-run and compare", "param-run", el("div", { class: "inline-form" }, rerun,
      field("Profile", simProfile), field(axis.kind === "rotary" ? "Target (deg)" : "Target (mm)", simTarget), field("Feed (mm/min)", simFeed), field("Duration (s)", simDuration), simulate),
      msg, cmpBox, metricsBox, simBox),
    section("Named sets", "param-sets", el("div", { class: "inline-form" }, field("Name", saveName), field("Reference (healthy)", saveRef), save),
      el("h3", {}, "Diff of two sets"), el("div", { class: "inline-form" }, field("Set A", diffA), field("Set B", diffB)), diffBox),
  );
  showDiff();
}

function residualDiff(before, after) {
  const names = Object.keys(after.metrics?.metrics || {});
  if (!names.length) return notice("The re-run returned no residual metrics.");
  const b = before?.metrics?.metrics || {};
  const a = after.metrics.metrics;
  return el("table", { class: "metrics", id: "residual-diff" },
    el("thead", {}, el("tr", {}, ["signal", "residual RMS before", "after", "change"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, names.map((n) => el("tr", { "data-signal": n }, el("td", {}, n), el("td", {}, num(b[n]?.rms)), el("td", { class: "after" }, num(a[n].rms)),
      el("td", {}, b[n]?.rms ? `${num(100 * (a[n].rms - b[n].rms) / b[n].rms, 3)} %` : "–")))));
}

function diffTable(a, b, preset) {
  if (!a || !b) return notice("Choose two sets.");
  // A calibrated set holds only what it fitted; everything else is the preset's value.
  const value = (s, n) => s.values?.[n] ?? preset[n]?.value ?? null;
  const names = [...new Set([...Object.keys(preset), ...Object.keys(a.values || {}), ...Object.keys(b.values || {})])];
  const differ = names.filter((n) => value(a, n) !== value(b, n));
  if (!differ.length) return notice("The two sets are identical.");
  return el("table", { class: "metrics", id: "diff-table" },
    el("thead", {}, el("tr", {}, ["name", "unit", "A", "B", "B − A", "change"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, differ.map((n) => {
      const va = value(a, n);
      const vb = value(b, n);
      const both = typeof va === "number" && typeof vb === "number";
      return el("tr", { "data-param": n }, el("td", {}, n), el("td", {}, unitLabel(preset[n]?.unit ?? "")), el("td", {}, num(va, 6)), el("td", {}, num(vb, 6)),
        el("td", {}, both ? num(vb - va, 4) : "–"), el("td", {}, both && va !== 0 ? `${num(100 * (vb - va) / Math.abs(va), 3)} %` : "–"));
    })));
}
