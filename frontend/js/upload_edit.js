// An upload's metadata edited in place (every field of the upload form, re-mapped from the
// stored file), and its deletion after a confirmation that says what goes.
import { api, urls } from "./api.js";
import { kindLabel } from "./format.js";
import { decodeHead, readHead } from "./csvhead.js";
import { el, errorNotice, field, formatBytes, notice, select, when } from "./dom.js";
import { mappingPanel } from "./upload_mapping.js";

/** Metadata PATCH /uploads/{id} accepts (the upload form's fields but machine and file), and those that are numbers. */
export const PATCHABLE = ["axis", "axis_map", "direction", "feed_mm_min", "units", "columns", "time_column", "sample_period_s", "content", "sample_rate_hz", "threshold_v", "recorded_at", "label"];
export const NUMBERS = new Set(["feed_mm_min", "sample_period_s", "sample_rate_hz", "threshold_v"]);
export const ENGINEER_ONLY = "needs an engineer login (you are a viewer)";

/** Viewers see uploads; engineers and admins change them. No role: a server without logins. */
export const canEdit = () => !["viewer", "uploader"].includes(document.body.dataset.role);

/** The PATCH body from the fields sent with an upload: `keys` (all metadata when null). */
export function patchFromSent(sent, keys) {
  const body = {};
  for (const k of keys || PATCHABLE.filter((x) => sent[x])) if (PATCHABLE.includes(k)) body[k] = fromInput(k, sent[k] ?? "");
  return body;
}

/** A form value as the JSON PATCH wants it: numbers as numbers, empty as null (label ""). */
export function fromInput(key, raw) {
  const v = String(raw).trim();
  if (key === "label") return v;
  if (!v) return null;
  if (NUMBERS.has(key)) return Number(v);
  if (key === "recorded_at") return new Date(v).toISOString();
  return v;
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

export function editRow(row, u, page) {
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
export function confirmDelete(u, uploads, page) {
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
    el("p", {}, el("strong", {}, u.original_filename), ` — ${u.machine} ${u.axis ?? "(no axis)"}, ${kindLabel(u.kind)}, ${formatBytes(u.size_bytes)}, received ${when(u.received_at)}${u.label ? `, "${u.label}"` : ""}.`),
    el("p", {}, what, " This cannot be undone."),
    el("div", { class: "inline-form" }, yes, el("button", { type: "button", class: "secondary", onclick: () => dialog.close() }, "Cancel")),
    msg);
  dialog.addEventListener("close", () => dialog.remove());
  page.root.append(dialog);
  dialog.showModal();
}
