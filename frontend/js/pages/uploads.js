// Uploads: drag and drop of many files with per-file progress (XMLHttpRequest upload events);
// a CSV is mapped first (its head read in the browser: which column is which signal, of
// which axis, sampled how); the server's message for a refused file and the way out of it
// (update the earlier upload); the processing queue; stored uploads with their full
// metadata editable and a delete that says what goes; the refused uploads.
import { jobLabel, kindLabel } from "../format.js";
import { api, optional, urls } from "../api.js";
import { ENGINEER_ONLY, PATCHABLE, canEdit, confirmDelete, editRow, patchFromSent } from "../upload_edit.js";
import { mappingQueue } from "../upload_mapping.js";
import { demoBadge, el, entitled, errorNotice, field, formatBytes, notice, section, select, when } from "../dom.js";

const ACTIVE = new Set(["queued", "processing"]);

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
  const axis = entitled(el("select", { id: "up-axis", name: "axis" }));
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
      text.replaceChildren(`stored as upload #${body.id} (${kindLabel(body.kind)}, ${body.status})${parts}${again} `, el("a", { href: urls.uploadEdit(body.id) }, "edit"));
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

// ---------------------------------------------------------------------------------------
// Queue, stored uploads (edit, delete), refusals, audit.

function renderQueue(box, jobs) {
  if (jobs === null) { box.replaceChildren(notice("The job queue is not available on this server.")); return; }
  if (!jobs.length) { box.replaceChildren(notice("No jobs yet: each upload queues its processing (features, comparison) here.")); return; }
  box.replaceChildren(el("table", { class: "jobs" },
    el("thead", {}, el("tr", {}, ["Job", "Upload", "Kind", "Status", "Progress", "Message", "Attempts", "Created", "Finished"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, jobs.map((j) => el("tr", { "data-job": j.id },
      el("td", {}, j.id), el("td", {}, j.upload_id ?? "–"), el("td", { title: j.kind }, jobLabel(j.kind)), el("td", { class: `status-${j.status}` }, j.status),
      el("td", {}, el("progress", { max: "1", value: String(j.status === "done" ? 1 : j.progress || 0), "aria-label": `job ${j.id} progress` })),
      el("td", {}, j.error ? el("span", { class: "error" }, j.error) : j.message || ""), el("td", {}, j.attempts),
      el("td", {}, when(j.created_at)), el("td", {}, when(j.finished_at)))))));
}

function renderUploads(box, uploads, page) {
  if (!uploads.length) { box.replaceChildren(notice("No uploads yet: drop a trace or an AE capture on the drop zone above.")); return; }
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
    el("td", {}, u.direction ?? "–"), el("td", {}, u.feed_mm_min ?? "–"), el("td", { title: u.kind }, kindLabel(u.kind)), file, el("td", {}, formatBytes(u.size_bytes)),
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
  return Object.entries(d).map(([k, v]) => `${k}: ${k === "kind" ? kindLabel(v) : value(v)}`).join(" · ");
}
