// Uploads: drag and drop of many files with per-file progress (XMLHttpRequest upload events);
// a CSV is mapped first (its head read in the browser: which column is which signal, of
// which axis, sampled how); the server's message for a refused file and the way out of it
// (update the earlier upload); the processing queue; stored uploads with their full
// metadata editable and a delete that says what goes; the refused uploads.
import { api, optional, urls } from "../api.js";
import { HEAD_BYTES, KINDS, axisMapField, columnsField, decodeHead, guessAxisMap, parseColumns, parsePairs, readHead } from "../csvhead.js";
import { demoBadge, el, errorNotice, field, formatBytes, notice, section, select, when } from "../dom.js";

const ACTIVE = new Set(["queued", "processing"]);
/** Metadata PATCH /uploads/{id} accepts (the upload form's fields but machine and file), and those that are numbers. */
const PATCHABLE = ["axis", "axis_map", "direction", "feed_mm_min", "units", "columns", "time_column", "sample_period_s", "content", "sample_rate_hz", "threshold_v", "recorded_at", "label"];
const NUMBERS = new Set(["feed_mm_min", "sample_period_s", "sample_rate_hz", "threshold_v"]);
const ENGINEER_ONLY = "needs an engineer login (you are a viewer)";

/** Viewers see uploads; engineers and admins change them. No role: a server without logins. */
const canEdit = () => !["viewer", "uploader"].includes(document.body.dataset.role);

export async function render(root, ctx) {
  const machines = await api.machines();
  const axesOf = (name) => (machines.find((m) => m.name === name)?.axes || []).map((a) => a.name);
  const f = metadataFields(machines, axesOf);
  const mappingBox = el("div", { id: "mapping-box" });
  const fileList = el("ul", { id: "upload-progress", class: "upload-progress", "aria-live": "polite" });
  const queueBox = el("div", { id: "job-queue" });
  const flash = el("div", { id: "upload-flash", "aria-live": "polite" });
  const tableBox = el("div", { id: "upload-list" });
  const refusalBox = el("div", { id: "refusal-list" });
  const auditBox = el("div", { id: "audit-list" });
  const sendNow = (file, extra = {}) => uploadOne(file, { ...formValues(f), ...extra }, fileList, refresh);
  const send = mappingQueue(f, axesOf, mappingBox, fileList, sendNow);
  const input = el("input", { id: "file-input", type: "file", multiple: true, class: "visually-hidden", "aria-label": "Choose files to upload" });
  input.addEventListener("change", () => { send([...input.files]); input.value = ""; });

  const form = el("form", { class: "inline-form", "aria-label": "Upload metadata", onsubmit: (e) => e.preventDefault() },
    field("Machine", f.machine), field("Axis", f.axis), field("Direction", f.direction), field("Feed (mm/min)", f.feed_mm_min),
    field("Recorded at (local time)", f.recorded_at), field("Label", f.label), field("Units (CSV)", f.units), field("Sample rate (Hz)", f.sample_rate_hz),
    field("Axis map", f.axis_map), field("Columns", f.columns), field("Time column", f.time_column), field("Sample period (s)", f.sample_period_s));
  root.append(
    section("Upload", "upload", canEdit() ? null : notice(`Uploading ${ENGINEER_ONLY}.`), form, dropZone(input, send), input, mappingBox, fileList),
    section("Processing queue", "queue", queueBox),
    section("Stored uploads", "stored", flash, canEdit() ? null : notice(`Editing and deleting uploads ${ENGINEER_ONLY}.`), tableBox),
    section("Refused uploads (not stored)", "refused", refusalBox),
    canEdit() ? section("Changes (audit log)", "audit", auditBox) : null,
  );

  const pageCtx = { axesOf, refresh: (force) => refresh(force), flash: (node) => flash.replaceChildren(node), root };
  let timer = null;
  let firstRender = true;
  let stopped = false; // results of uploads still in flight call refresh after the page is left
  async function refresh(force = false) {
    if (stopped) return;
    const [jobs, uploads] = await Promise.all([optional(api.jobs({ limit: 50 })).catch(() => null), api.uploads({ limit: 200 })]);
    if (stopped) return;
    renderQueue(queueBox, jobs);
    if (force || !tableBox.querySelector(".edit-row")) renderUploads(tableBox, uploads, pageCtx);
    if (firstRender && ctx.query.edit) await openEdit(tableBox, Number(ctx.query.edit), uploads, pageCtx);
    firstRender = false;
    await Promise.all([renderRefusals(refusalBox), canEdit() ? renderAudit(auditBox) : null]);
    const busy = (jobs || []).some((j) => ACTIVE.has(j.status)) || uploads.some((u) => ACTIVE.has(u.status));
    clearTimeout(timer);
    if (!stopped) timer = setTimeout(refresh, busy ? 1000 : 5000);
  }
  await refresh();
  return () => { stopped = true; clearTimeout(timer); };
}

/** The upload form's inputs, by form field name. */
function metadataFields(machines, axesOf) {
  const machine = select(machines.map((m) => [m.name, m.name]), machines[0]?.name, { id: "up-machine", name: "machine" });
  const axis = el("select", { id: "up-axis", name: "axis" });
  const fillAxes = () => axis.replaceChildren(el("option", { value: "" }, "(from the file)"), ...axesOf(machine.value).map((a) => el("option", { value: a }, a)));
  machine.addEventListener("change", fillAxes);
  fillAxes();
  return {
    machine, axis,
    direction: select([["", "(unknown)"], ["+", "+"], ["-", "−"]], "", { id: "up-direction", name: "direction" }),
    feed_mm_min: el("input", { id: "up-feed", name: "feed_mm_min", type: "number", min: "0", step: "any", placeholder: "e.g. 10000" }),
    recorded_at: el("input", { id: "up-recorded", name: "recorded_at", type: "datetime-local", step: "1" }),
    label: el("input", { id: "up-label", name: "label", type: "text", maxlength: "128" }),
    units: el("input", { id: "up-units", name: "units", type: "text", placeholder: "pos=mm,speed=mm/min (CSV traces)" }),
    sample_rate_hz: el("input", { id: "up-rate", name: "sample_rate_hz", type: "number", min: "0", step: "any", placeholder: "AE files without one" }),
    axis_map: el("input", { id: "up-axis-map", name: "axis_map", type: "text", placeholder: "X1=X, Y1=Y1 or 7=C" }),
    columns: el("input", { id: "up-columns", name: "columns", type: "text", class: "wide", placeholder: "position_setpoint=X1_Cmd:mm, current=X1_I:A" }),
    time_column: el("input", { id: "up-time-column", name: "time_column", type: "text", placeholder: "default: Time, t, …" }),
    sample_period_s: el("input", { id: "up-sample-period", name: "sample_period_s", type: "number", min: "0", step: "any", placeholder: "CSV without time" }),
  };
}

/** The form fields as sent (recorded_at as UTC ISO 8601). */
function formValues(f) {
  const out = {};
  for (const [k, node] of Object.entries(f)) out[k] = node.value.trim();
  out.recorded_at = f.recorded_at.value ? new Date(f.recorded_at.value).toISOString() : "";
  return out;
}

function dropZone(input, send) {
  const zone = el("div", { id: "drop-zone", class: "drop-zone", role: "button", tabindex: "0", "aria-describedby": "drop-help", "aria-label": "Drop files here or choose files" },
    el("strong", {}, "Drop trace or AE files here"), el("span", { id: "drop-help", class: "muted" }, " or press Enter / click to choose files (SINUMERIK XML, CSV, TiePie, .mat, .tdms, .tradb/.pridb, .wav, .npy); a CSV is mapped before it is sent"));
  zone.addEventListener("click", () => input.click());
  zone.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); input.click(); } });
  zone.addEventListener("dragover", (e) => { e.preventDefault(); zone.classList.add("over"); });
  zone.addEventListener("dragleave", () => zone.classList.remove("over"));
  zone.addEventListener("drop", (e) => { e.preventDefault(); zone.classList.remove("over"); send([...e.dataTransfer.files]); });
  return zone;
}

/**
 * send(files): other files go at once; CSV files wait, one mapping panel at a time, until
 * "Upload with this mapping" (the panel fills the form's fields, restored afterwards) or Cancel.
 */
function mappingQueue(f, axesOf, box, fileList, sendNow) {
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
function mappingPanel(opts) {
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

// ---------------------------------------------------------------------------------------
// Sending one file, and its result line.

function uploadOne(file, meta, list, refresh) {
  const bar = el("progress", { max: "1", value: "0", "aria-label": `upload progress of ${file.name}` });
  const text = el("span", { class: "muted" }, "sending…");
  const item = el("li", { class: "upload-item", "data-file": file.name }, el("span", { class: "file" }, `${file.name} (${formatBytes(file.size)})`), bar, text);
  list.prepend(item);
  const form = new FormData();
  for (const [k, v] of Object.entries(meta)) if (v) form.append(k, v);
  form.append("file", file, file.name);
  api.uploadFile(form, (p) => { bar.value = p; text.textContent = `${Math.round(100 * p)} %`; }).then(({ status, body }) => {
    if (status === 201 || status === 200) {
      bar.value = 1;
      item.classList.add("ok");
      item.dataset.uploadId = body.id;
      const again = body.updated ? " — the same content had failed before: that upload was updated with these values and is processed again"
        : status === 200 ? " — the same content was stored before" : "";
      const parts = body.parts?.length ? ` — axes ${(body.axes || []).join(", ")} as uploads #${[body.id, ...body.parts].join(", #")}` : "";
      text.replaceChildren(`stored as upload #${body.id} (${body.kind}, ${body.status})${parts}${again} `, el("a", { href: urls.uploadEdit(body.id) }, "edit"));
      refresh();
    } else if (status === 409 && body.upload_id) {
      item.classList.add("conflict");
      text.replaceChildren(conflict(body, meta, refresh));
    } else {
      item.classList.add("rejected");
      const where = body.field ? ` [${body.field}]` : "";
      text.replaceChildren(el("span", { class: "error", role: "alert" }, `rejected (${status})${where}: ${body.detail || "no message"}`));
      refresh(); // the refusal is listed below
    }
  });
}

/** 409: the same file is stored as upload N with other metadata; offer to update N. */
function conflict(body, sent, refresh) {
  const id = body.upload_id;
  const differs = body.differs || {};
  const keys = Object.keys(differs);
  const fixed = keys.filter((k) => !PATCHABLE.includes(k));
  const out = el("span", { class: "conflict-msg" });
  const msg = el("span", { "aria-live": "polite" });
  const update = el("button", { type: "button", class: "small", disabled: !canEdit(), title: canEdit() ? null : ENGINEER_ONLY, onclick: async () => {
    update.disabled = true;
    msg.replaceChildren(" updating…");
    try {
      const u = await api.editUpload(id, patchFromSent(sent, keys.length ? keys : null));
      msg.replaceChildren(el("span", { class: "ok-text" }, ` upload #${u.id} updated (${u.status}) `), el("a", { href: urls.uploadEdit(u.id) }, "see it"));
      update.remove();
      refresh();
    } catch (e) {
      update.disabled = false;
      msg.replaceChildren(el("span", { class: "error", role: "alert" }, ` update refused (${e.status})${e.field ? ` [${e.field}]` : ""}: ${e.message}`));
    }
  } }, `Update upload #${id} with these values`);
  out.append(el("span", { class: "warn-text", role: "alert" }, `not stored (409): ${body.detail}`));
  if (keys.length) out.append(el("ul", { class: "differs small" }, keys.map((k) => el("li", {}, `${k}: ${show(differs[k]?.[0])} (stored) → ${show(differs[k]?.[1])} (sent)`))));
  if (fixed.length) out.append(el("div", { class: "muted small" }, `${fixed.join(", ")} cannot be changed by an update: delete upload #${id} and upload again for that.`));
  out.append(" ", update, msg);
  return out;
}

const show = (v) => (v === null || v === undefined || v === "" ? "–" : String(v));

/** The PATCH body from the fields sent with an upload: `keys` (all metadata when null). */
function patchFromSent(sent, keys) {
  const body = {};
  for (const k of keys || PATCHABLE.filter((x) => sent[x])) if (PATCHABLE.includes(k)) body[k] = fromInput(k, sent[k] ?? "");
  return body;
}

/** A form value as the JSON PATCH wants it: numbers as numbers, empty as null (label ""). */
function fromInput(key, raw) {
  const v = String(raw).trim();
  if (key === "label") return v;
  if (!v) return null;
  if (NUMBERS.has(key)) return Number(v);
  if (key === "recorded_at") return new Date(v).toISOString();
  return v;
}

// ---------------------------------------------------------------------------------------
// Queue, stored uploads (edit, delete), refusals, audit.

function renderQueue(box, jobs) {
  if (jobs === null) { box.replaceChildren(notice("The job queue is not available on this server.")); return; }
  if (!jobs.length) { box.replaceChildren(notice("No jobs yet.")); return; }
  box.replaceChildren(el("table", { class: "jobs" },
    el("thead", {}, el("tr", {}, ["Job", "Upload", "Kind", "Status", "Progress", "Message", "Attempts", "Created", "Finished"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, jobs.map((j) => el("tr", { "data-job": j.id },
      el("td", {}, j.id), el("td", {}, j.upload_id ?? "–"), el("td", {}, j.kind), el("td", { class: `status-${j.status}` }, j.status),
      el("td", {}, el("progress", { max: "1", value: String(j.status === "done" ? 1 : j.progress || 0), "aria-label": `job ${j.id} progress` })),
      el("td", {}, j.error ? el("span", { class: "error" }, j.error) : j.message || ""), el("td", {}, j.attempts),
      el("td", {}, when(j.created_at)), el("td", {}, when(j.finished_at)))))));
}

function renderUploads(box, uploads, page) {
  if (!uploads.length) { box.replaceChildren(notice("No uploads yet.")); return; }
  box.replaceChildren(el("div", { class: "scroll" }, el("table", { id: "stored-uploads" },
    el("thead", {}, el("tr", {}, ["#", "Received", "Recorded", "Machine", "Axis", "Dir.", "Feed (mm/min)", "Kind", "File", "Size", "Status", "Label", ""].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, uploads.map((u) => uploadRow(u, uploads, page))))));
}

function uploadRow(u, uploads, page) {
  const file = el("td", {}, el("a", { href: urls.uploadContent(u.id) }, u.original_filename || `upload-${u.id}`));
  if (u.is_demo) file.append(" ", demoBadge());
  if (u.source_upload_id) file.append(el("div", { class: "muted small" }, `axis ${u.axis ?? "?"} of the file held by upload #${u.source_upload_id}`));
  const notes = u.summary?.notes || [];
  const status = el("td", { class: `status-${u.status}` }, u.status, u.error ? el("div", { class: "error small" }, u.error) : null,
    notes.length ? el("details", { class: "notes muted small" }, el("summary", {}, notes.length === 1 ? "1 note" : `${notes.length} notes`), el("ul", {}, notes.map((n) => el("li", {}, n)))) : null);
  const view = u.kind.includes("trace") && u.axis ? urls.axisView(u.machine, u.axis, u.id) : urls.aeView(u.id);
  const gate = (attrs) => (canEdit() ? attrs : { ...attrs, disabled: true, title: ENGINEER_ONLY });
  const actions = el("td", { class: "actions" }, el("a", { href: view }, "open"));
  if (u.status === "failed") actions.append(" ", el("button", gate({ type: "button", class: "small", onclick: async () => { await api.retry(u.id).catch(() => null); page.refresh(true); } }), `Retry ${u.id}`));
  actions.append(" ", el("button", gate({ type: "button", class: "small", "aria-label": `Edit metadata of upload ${u.id}`, onclick: (e) => editRow(e.target.closest("tr"), u, page) }), "edit"));
  actions.append(" ", el("button", gate({ type: "button", class: "small danger", "aria-label": `Delete upload ${u.id}`, onclick: () => confirmDelete(u, uploads, page) }), "delete"));
  return el("tr", { "data-upload": u.id },
    el("td", {}, u.id), el("td", {}, when(u.received_at)), el("td", {}, when(u.recorded_at)), el("td", {}, u.machine), el("td", {}, u.axis ?? "–"),
    el("td", {}, u.direction ?? "–"), el("td", {}, u.feed_mm_min ?? "–"), el("td", {}, u.kind), file, el("td", {}, formatBytes(u.size_bytes)),
    status, el("td", {}, u.label || ""), actions);
}

/** `#/uploads?edit=ID`: that upload's edit row, open and in view (fetched if not listed). */
async function openEdit(box, id, uploads, page) {
  let u = uploads.find((x) => x.id === id);
  if (!u) {
    u = await api.upload(id).catch(() => null);
    if (!u) { page.flash(notice(`Upload #${id} does not exist (any more).`, "muted")); return; }
    renderUploads(box, [u, ...uploads], page);
  }
  const row = box.querySelector(`tr[data-upload='${id}']`);
  if (!canEdit()) { row?.scrollIntoView({ block: "center" }); return; }
  editRow(row, u, page);
  row.nextElementSibling?.scrollIntoView({ block: "center" });
  row.nextElementSibling?.querySelector("select, input")?.focus();
}

/** Local "YYYY-MM-DDTHH:MM:SS" for a datetime-local input. */
function localInput(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  const p = (n) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${p(d.getMonth() + 1)}-${p(d.getDate())}T${p(d.getHours())}:${p(d.getMinutes())}:${p(d.getSeconds())}`;
}

/** The stored values of an upload as the edit row's inputs hold them. */
function editValues(u) {
  const o = u.options || {};
  return {
    axis: u.axis ?? "", axis_map: o.axis_map ?? "", direction: u.direction ?? "", feed_mm_min: u.feed_mm_min ?? "",
    units: o.units ?? "", columns: o.columns ?? "", time_column: o.time_column ?? "", sample_period_s: o.sample_period_s ?? "",
    content: o.content ?? "", sample_rate_hz: o.sample_rate_hz ?? "", recorded_at: localInput(u.recorded_at), label: u.label ?? "",
  };
}

function editRow(row, u, page) {
  if (row.nextElementSibling?.classList.contains("edit-row")) { row.nextElementSibling.querySelector("input, select")?.focus(); return; }
  const before = editValues(u);
  const axes = page.axesOf(u.machine);
  const inputs = {
    axis: select([...(u.axis ? [] : [["", "(none)"]]), ...axes.map((a) => [a, a])], before.axis, { name: "axis" }),
    axis_map: el("input", { type: "text", name: "axis_map", value: before.axis_map, placeholder: "X1=X or 7=C" }),
    direction: select([["", "(unknown)"], ["+", "+"], ["-", "−"]], before.direction, { name: "direction" }),
    feed_mm_min: el("input", { type: "number", step: "any", min: "0", name: "feed_mm_min", value: before.feed_mm_min }),
    units: el("input", { type: "text", name: "units", value: before.units, placeholder: "pos=mm,speed=mm/min" }),
    columns: el("input", { type: "text", name: "columns", class: "wide", value: before.columns, placeholder: "position_setpoint=X1_Cmd:mm, …" }),
    time_column: el("input", { type: "text", name: "time_column", value: before.time_column }),
    sample_period_s: el("input", { type: "number", step: "any", min: "0", name: "sample_period_s", value: before.sample_period_s }),
    content: select([["", "(from the file)"], ["trace", "trace"], ["ae", "AE capture"]], before.content, { name: "content" }),
    sample_rate_hz: el("input", { type: "number", step: "any", min: "0", name: "sample_rate_hz", value: before.sample_rate_hz }),
    recorded_at: el("input", { type: "datetime-local", step: "1", name: "recorded_at", value: before.recorded_at }),
    label: el("input", { type: "text", maxlength: "128", name: "label", value: before.label }),
  };
  const msg = el("div", { class: "edit-msg", "aria-live": "polite" });
  const mapBox = el("div", {});
  const holder = u.source_upload_id;
  const remap = el("button", { type: "button", class: "small", disabled: Boolean(holder), title: holder ? `the file is held by upload #${holder}: re-map it there` : null,
    onclick: () => remapFromFile(u, inputs, page, mapBox, msg) }, "Map columns from the file…");
  const fromHolder = holder ? el("p", { class: "muted small" }, `Axis ${u.axis ?? "?"} of the file held by upload #${holder}: how the file is read (axis, axis map, units, columns, time base) is changed there — `,
    el("a", { href: urls.uploadEdit(holder) }, `edit upload #${holder}`), ".") : null;
  const close = el("button", { type: "button", class: "secondary", onclick: () => { form.closest("tr").remove(); } }, "Cancel");
  const form = el("form", { class: "edit-form", "aria-label": `Metadata of upload ${u.id}` },
    el("div", { class: "inline-form" }, field("Axis", inputs.axis), field("Direction", inputs.direction), field("Feed (mm/min)", inputs.feed_mm_min),
      field("Recorded at (local time)", inputs.recorded_at), field("Label", inputs.label)),
    el("div", { class: "inline-form" }, field("Content", inputs.content), field("Axis map", inputs.axis_map), field("Units", inputs.units), field("Columns", inputs.columns),
      field("Time column", inputs.time_column), field("Sample period (s)", inputs.sample_period_s), field("Sample rate (Hz)", inputs.sample_rate_hz), remap),
    fromHolder, mapBox,
    el("div", { class: "inline-form" }, el("button", { type: "submit" }, "Save"), close,
      el("span", { class: "muted small" }, "Saving processes the upload again with the new values; nothing changes when they cannot be processed.")),
    msg);
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    for (const node of Object.values(inputs)) node.removeAttribute("aria-invalid");
    const body = {};
    for (const [k, node] of Object.entries(inputs)) if (String(node.value).trim() !== String(before[k]).trim()) body[k] = fromInput(k, node.value);
    if (!Object.keys(body).length) { msg.replaceChildren(notice("Nothing changed.")); return; }
    msg.replaceChildren(notice("saving and processing again…"));
    try {
      const saved = await api.editUpload(u.id, body);
      form.closest("tr").remove();
      page.flash(notice(`Upload #${u.id} saved (${Object.keys(body).join(", ")}); status ${saved.status}.`, "ok"));
      page.refresh(true);
    } catch (err) {
      if (err.field && inputs[err.field]) inputs[err.field].setAttribute("aria-invalid", "true");
      msg.replaceChildren(errorNotice({ message: `${err.status ? `${err.status}` : ""}${err.field ? ` [${err.field}]` : ""}: ${err.message}`, notAvailable: err.notAvailable }, "Not saved"));
    }
  });
  row.after(el("tr", { class: "edit-row", "data-edit": u.id }, el("td", { colspan: 13 }, form)));
}

/** The mapping panel on a stored upload's file head; it fills the edit row's inputs. */
async function remapFromFile(u, inputs, page, box, msg) { // u holds its file (not a per-axis part)
  box.replaceChildren(notice("reading the file…"));
  let head;
  try {
    const { bytes, truncated } = await api.uploadHead(u.id);
    head = readHead(decodeHead(bytes, truncated));
  } catch (e) {
    box.replaceChildren(errorNotice(e, "Reading the stored file"));
    return;
  }
  if (!head) { box.replaceChildren(notice("This file does not read as a CSV table: there are no columns to map.")); return; }
  const saved = Object.fromEntries(Object.entries(inputs).map(([k, n]) => [k, n.value]));
  box.replaceChildren(mappingPanel({
    title: `Map the columns of ${u.original_filename}`, head, machineAxes: page.axesOf(u.machine), targets: inputs, sendLabel: "Use this mapping",
    onSend: () => { box.replaceChildren(); msg.replaceChildren(notice("Mapping filled in: press Save to process the upload with it.")); },
    onCancel: () => { for (const [k, v] of Object.entries(saved)) inputs[k].value = v; box.replaceChildren(); },
  }));
}

/** A <dialog> naming the upload and what goes with it; DELETE on confirmation. */
function confirmDelete(u, uploads, page) {
  const made = uploads.filter((x) => x.source_upload_id === u.id);
  const msg = el("div", { "aria-live": "polite" });
  const dialog = el("dialog", { id: "delete-dialog", class: "confirm", "aria-labelledby": "delete-title" });
  const yes = el("button", { type: "button", class: "danger", onclick: async () => {
    yes.disabled = true;
    msg.replaceChildren(notice("deleting…"));
    try {
      const out = await api.deleteUpload(u.id);
      dialog.close();
      page.flash(notice(out.message || `Deleted upload(s) ${out.deleted.map((i) => `#${i}`).join(", ")}.`, "ok"));
      page.refresh(true);
    } catch (e) {
      yes.disabled = false;
      msg.replaceChildren(errorNotice(e, "Not deleted"));
    }
  } }, `Delete upload #${u.id}`);
  const what = u.source_upload_id
    ? `This removes its signals and results (comparison, features). The file stays with upload #${u.source_upload_id}.`
    : `This removes the stored file, its signals and its results (comparison, features, jobs)${made.length ? `, and the upload(s) ${made.map((x) => `#${x.id} (axis ${x.axis ?? "?"})`).join(", ")} made from the same file` : ""}.`;
  dialog.append(
    el("h3", { id: "delete-title" }, `Delete upload #${u.id}?`),
    el("p", {}, el("strong", {}, u.original_filename), ` — ${u.machine} ${u.axis ?? "(no axis)"}, ${u.kind}, ${formatBytes(u.size_bytes)}, received ${when(u.received_at)}${u.label ? `, "${u.label}"` : ""}.`),
    el("p", {}, what, " This cannot be undone."),
    el("div", { class: "inline-form" }, yes, el("button", { type: "button", class: "secondary", onclick: () => dialog.close() }, "Cancel")),
    msg);
  dialog.addEventListener("close", () => dialog.remove());
  page.root.append(dialog);
  dialog.showModal();
}

async function renderRefusals(box) {
  let rows;
  try {
    rows = await api.refusals({ limit: 20 });
  } catch (e) {
    box.replaceChildren(errorNotice(e, "Refused uploads"));
    return;
  }
  if (!rows.length) { box.replaceChildren(notice("No refused uploads.")); return; }
  box.replaceChildren(el("table", { id: "refusals" },
    el("thead", {}, el("tr", {}, ["When", "Machine", "Axis", "File", "Status", "Field", "Why"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, rows.map((r) => el("tr", { "data-refusal": r.id },
      el("td", {}, when(r.at)), el("td", {}, r.machine ?? "–"), el("td", {}, r.axis ?? "–"), el("td", {}, r.filename ?? "–"),
      el("td", { class: "status-failed" }, r.status_code), el("td", {}, r.field ?? "–"), el("td", {}, r.message))))),
  el("p", { class: "muted small" }, "Nothing of these was stored: send the file again with the fields the message names."));
}

async function renderAudit(box) {
  let rows;
  try {
    rows = await api.audit({ limit: 20 });
  } catch (e) {
    box.replaceChildren(errorNotice(e, "Audit log"));
    return;
  }
  if (!rows.length) { box.replaceChildren(notice("No changes recorded yet.")); return; }
  box.replaceChildren(el("table", { id: "audit-table" },
    el("thead", {}, el("tr", {}, ["When", "Who", "Action", "Subject", "Detail"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, rows.map((r) => el("tr", { "data-audit": r.id },
      el("td", {}, when(r.at)), el("td", {}, r.actor), el("td", {}, r.action), el("td", {}, r.subject),
      el("td", { class: "small" }, auditDetail(r.detail)))))));
}

/** {changes: {label: "x"}, deleted: [5, 6]} -> "changes: label=x · deleted: 5, 6". */
function auditDetail(d) {
  if (d === null || typeof d !== "object") return show(d);
  const value = (v) => (Array.isArray(v) ? v.join(", ") : v && typeof v === "object" ? Object.entries(v).map(([k, x]) => `${k}=${show(x)}`).join(", ") : show(v));
  return Object.entries(d).map(([k, v]) => `${k}: ${value(v)}`).join(" · ");
}
