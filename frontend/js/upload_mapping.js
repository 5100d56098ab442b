// The column mapping of a CSV before it is sent (or re-mapped from the stored file): its head
// read in the browser, one select per signal kind and file axis, the units, the file axes'
// machine axes, the time base and the content; written into the upload form's fields.
import { el, field, notice, select } from "./dom.js";
import { HEAD_BYTES, KINDS, axisMapField, columnsField, decodeHead, guessAxisMap, parseColumns, parsePairs, readHead } from "./csvhead.js";

/**
 * send(files): other files go at once; CSV files wait, one mapping panel at a time, until
 * "Upload with this mapping" (the panel fills the form's fields, restored afterwards) or Cancel.
 */
export function mappingQueue(f, axesOf, box, fileList, sendNow) {
  const pending = [];
  const next = () => {
    const item = pending.shift();
    if (!item) { box.replaceChildren(); return; }
    const saved = Object.fromEntries(["axis", "axis_map", "columns", "time_column", "sample_period_s"].map((k) => [k, f[k].value]));
    const restore = () => { for (const [k, v] of Object.entries(saved)) f[k].value = v; };
    box.replaceChildren(mappingPanel({
      title: `Map the columns of ${item.file.name}`, head: item.head, machineAxes: axesOf(f.machine.value), targets: f,
      waiting: pending.length, sendLabel: "Upload with this mapping",
      onSend: (extra) => { sendNow(item.file, extra); restore(); next(); },
      onCancel: () => {
        fileList.prepend(el("li", { class: "upload-item", "data-file": item.file.name }, el("span", { class: "file" }, item.file.name), el("span", {}, ""), el("span", { class: "muted" }, "not sent (cancelled)")));
        restore();
        next();
      },
    }));
    box.querySelector("select, input")?.focus();
  };
  return async (files) => {
    const idle = !pending.length && !box.firstChild;
    for (const file of files) {
      const head = await csvHead(file);
      if (head) pending.push({ file, head }); else sendNow(file);
    }
    if (idle && pending.length) next();
  };
}

/** The head of a file when it reads as a delimited table (a CSV to map), else null. */
async function csvHead(file) {
  try {
    const bytes = new Uint8Array(await file.slice(0, HEAD_BYTES).arrayBuffer());
    return readHead(decodeHead(bytes, file.size > HEAD_BYTES));
  } catch (e) {
    console.warn(`could not read the head of ${file.name}`, e);
    return null;
  }
}

// ---------------------------------------------------------------------------------------
// The mapping panel: one select per signal kind (and axis in the file), a unit per kind, the
// file axes' machine axes, the time base, the content. It writes the form fields `targets`
// (axis, axis_map, columns, time_column, sample_period_s) as the user chooses.

let panels = 0; // numbers each panel's radio group (an edit row may hold a panel too)

/**
 * @param {{title, head, machineAxes: string[], targets, waiting?: number, sendLabel: string,
 *   allowAll?: boolean, onSend: (extra: object) => void, onCancel: () => void}} opts
 *   targets: the inputs it fills (axis, axis_map, columns, time_column, sample_period_s,
 *   content when present); what they already hold is kept over the guess from the names.
 *   allowAll (default true): offer "all axes (one upload each)" for a file of several axes.
 */
export function mappingPanel(opts) {
  const { head, machineAxes, targets } = opts;
  const guessedMap = guessAxisMap(head.fileAxes, machineAxes);
  const fileAxisOf = (machineAxis) => head.fileAxes.find((fa) => guessedMap[fa] === machineAxis);
  const multi = head.fileAxes.length > 1;
  const allowAll = multi && opts.allowAll !== false;
  const initialAxis = targets.axis.value;
  const state = {
    content: head.content,
    chosen: !head.fileAxes.length ? [""] : initialAxis ? [fileAxisOf(initialAxis) || head.fileAxes[0]] : allowAll ? [...head.fileAxes] : [head.fileAxes[0]],
    map: { ...guessedMap },
    cols: Object.fromEntries((head.fileAxes.length ? head.fileAxes : [""]).map((fa) => [fa, { ...(head.guess[fa] || {}) }])),
    units: {},
    time: head.timeColumn || "",
    period: targets.sample_period_s.value,
  };
  if (initialAxis && state.chosen.length === 1 && state.chosen[0]) state.map[state.chosen[0]] = initialAxis;
  for (const [kind] of KINDS) {
    const col = head.columns.find((c) => c.name === state.cols[state.chosen[0]]?.[kind]);
    state.units[kind] = col?.unit || "";
  }
  keepGiven(state, targets, head, allowAll);

  const body = el("div", {});
  const warnings = el("ul", { class: "mapping-warnings", "aria-live": "polite" });
  const columnNames = head.columns.map((c) => c.name);

  function sync() {
    const trace = state.content === "trace";
    const withAxis = state.chosen.length > 1;
    const rows = trace ? state.chosen.flatMap((fa) => KINDS.map(([kind]) => ({ kind, fileAxis: fa, column: state.cols[fa]?.[kind] || "", unit: state.units[kind] }))) : [];
    targets.columns.value = columnsField(rows, withAxis);
    targets.axis_map.value = trace ? axisMapField(Object.fromEntries(state.chosen.filter(Boolean).map((fa) => [fa, state.map[fa] || ""]))) : "";
    if (trace && state.chosen.length === 1 && state.chosen[0] && state.map[state.chosen[0]]) targets.axis.value = state.map[state.chosen[0]];
    else if (withAxis && [...targets.axis.options].some((o) => o.value === "")) targets.axis.value = ""; // "(from the file)"
    targets.time_column.value = trace ? state.time : "";
    targets.sample_period_s.value = trace && !state.time ? state.period : "";
    if (targets.content) targets.content.value = state.content; // the edit row has the field; the upload form sends it on Upload
    warnings.replaceChildren(...problems(state, trace).map((w) => el("li", {}, w)));
  }

  function draw() {
    const trace = state.content === "trace";
    body.replaceChildren(...(trace ? [axisChoice(), timeChoice(), signalTable()] : [notice("Sent as an AE capture (a TiePie-style CSV): the sample rate comes from the file or the Sample rate field.")]));
    sync();
  }

  function axisChoice() {
    if (!head.fileAxes.length) return null;
    const out = el("div", { class: "inline-form" });
    if (multi) {
      const all = "__all__";
      const choices = head.fileAxes.map((fa) => [fa, fa]);
      if (allowAll) choices.push([all, `all ${head.fileAxes.length} axes (one upload each)`]);
      const pick = select(choices, state.chosen.length > 1 ? all : state.chosen[0], {});
      pick.addEventListener("change", () => { state.chosen = pick.value === all ? [...head.fileAxes] : [pick.value]; draw(); });
      out.append(field("Axis in file", pick));
    }
    for (const fa of state.chosen) {
      const to = select([["", "(not used)"], ...machineAxes.map((a) => [a, a])], state.map[fa] || "", { "data-file-axis": fa });
      to.addEventListener("change", () => { state.map[fa] = to.value; sync(); });
      out.append(field(`${fa} is axis`, to));
    }
    return out;
  }

  function timeChoice() {
    const pick = select([["", "(none: fixed sample period)"], ...columnNames.map((n) => [n, n])], state.time);
    const period = el("input", { type: "number", min: "0", step: "any", value: state.period, placeholder: "e.g. 0.1" });
    const periodField = field("No time column: sample period (s)", period);
    periodField.hidden = Boolean(state.time);
    pick.addEventListener("change", () => { state.time = pick.value; periodField.hidden = Boolean(state.time); sync(); });
    period.addEventListener("input", () => { state.period = period.value.trim(); sync(); });
    return el("div", { class: "inline-form" }, field("Time column in file", pick), periodField);
  }

  function signalTable() {
    const options = [["", "(none)"], ...columnNames.map((n) => [n, n])];
    const axisHead = (fa) => (fa ? `${fa} column` : "Column");
    const rows = KINDS.map(([kind, text]) => {
      const cells = state.chosen.map((fa) => {
        const pick = select(options, state.cols[fa]?.[kind] || "", { "aria-label": `${fa ? `${fa} ` : ""}${text} column`, "data-kind": kind, "data-file-axis": fa });
        pick.addEventListener("change", () => { state.cols[fa] = { ...state.cols[fa], [kind]: pick.value }; sync(); });
        return el("td", {}, pick);
      });
      const unit = el("input", { type: "text", size: "7", value: state.units[kind], placeholder: UNIT_HINT[kind], "aria-label": `${text} unit`, "data-kind": kind });
      unit.addEventListener("input", () => { state.units[kind] = unit.value.trim(); sync(); });
      return el("tr", { "data-kind": kind }, el("th", { scope: "row" }, text), ...cells, el("td", {}, unit));
    });
    return el("div", { class: "scroll" }, el("table", { class: "mapping" },
      el("thead", {}, el("tr", {}, el("th", { scope: "col" }, "Signal"), ...state.chosen.map((fa) => el("th", { scope: "col" }, axisHead(fa))), el("th", { scope: "col" }, "Unit"))),
      el("tbody", {}, rows)),
    el("p", { class: "muted small" }, "An empty unit: the server assumes the one shown in grey (deg and deg/min on a rotary axis) and says so in the upload's notes."));
  }

  const group = `map-content-${++panels}`;
  const contentPick = el("fieldset", { class: "choice" }, el("legend", {}, "Content"),
    ...[["trace", "Trace (positions, currents)"], ["ae", "AE capture"]].map(([v, text]) => el("label", {},
      el("input", { type: "radio", name: group, value: v, checked: state.content === v, onchange: () => { state.content = v; draw(); } }), ` ${text}`)));
  const info = [`delimiter ${JSON.stringify(head.delimiter)}`, `${head.columns.length} columns`,
    head.timeColumn ? `time column ${head.timeColumn}` : "no time column", head.fileAxes.length ? `axes in the file: ${head.fileAxes.join(", ")}` : null,
    head.metadata.length ? `${head.metadata.length} metadata line(s) above the header` : null].filter(Boolean).join(" · ");
  const send = el("button", { type: "button", onclick: () => opts.onSend(state.content === "trace" ? { content: "trace" } : { content: "ae", columns: "", units: "" }) }, opts.sendLabel);
  const cancel = el("button", { type: "button", class: "secondary", onclick: () => opts.onCancel() }, "Cancel");
  draw();
  return el("div", { class: "mapping-panel", role: "group", "aria-label": opts.title },
    el("h3", {}, opts.title), el("p", { class: "muted small" }, `Read from the first ${HEAD_BYTES / 1024} KiB: ${info}.`,
      opts.waiting ? ` ${opts.waiting} more file(s) wait for their mapping.` : ""),
    contentPick, body, warnings, el("div", { class: "inline-form" }, send, cancel));
}

/**
 * What the target fields already say (a stored upload's mapping, or what the user typed)
 * wins over the guess from the names: columns, units, axis map, time column.
 */
function keepGiven(state, targets, head, allowAll) {
  const given = parseColumns(targets.columns.value).filter((g) => state.cols[g.fileAxis] !== undefined || g.fileAxis === "");
  const axes = [...new Set(given.map((g) => g.fileAxis))];
  if (given.length) {
    for (const fa of Object.keys(state.cols)) state.cols[fa] = {};
    for (const g of given) {
      const fa = g.fileAxis || state.chosen[0];
      state.cols[fa] = { ...(state.cols[fa] || {}), [g.kind]: g.column };
      if (g.unit) state.units[g.kind] = g.unit;
    }
    if (axes.length > 1 && allowAll) state.chosen = [...head.fileAxes];
    else if (axes.length === 1 && axes[0]) state.chosen = [axes[0]];
  }
  Object.assign(state.map, parsePairs(targets.axis_map.value));
  if (targets.time_column.value) state.time = targets.time_column.value;
}

const UNIT_HINT = { position_setpoint: "mm", position_actual: "mm", current: "A", following_error: "mm", velocity_setpoint: "mm/min", velocity_actual: "mm/min", torque: "Nm" };

const MEASURED = ["position_actual", "following_error", "velocity_actual", "current"];

/** What the server will refuse or not compare (backend/ingest/axes.py), said before sending. */
function problems(state, trace) {
  if (!trace) return [];
  const out = [];
  for (const fa of state.chosen) {
    const name = fa || "The file";
    const cols = state.cols[fa] || {};
    if (!cols.position_setpoint) out.push(`${name}: no position setpoint column — a trace is refused without one (the model is driven by it).`);
    if (!MEASURED.some((k) => cols[k])) out.push(`${name}: no measured column (actual position, following error, actual velocity or current) — nothing to compare.`);
    if (fa && !state.map[fa]) out.push(`${fa}: not mapped to an axis — its signals are kept, not compared.`);
  }
  if (!state.time && !state.period) out.push("No time column: give the sample period (s).");
  return out;
}
