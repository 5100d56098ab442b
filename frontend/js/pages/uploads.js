// Uploads: drag and drop of many files with per-file progress (XMLHttpRequest upload events),
// the parser's message for a rejected file, the processing queue, the stored uploads.
import { api, optional, urls } from "../api.js";
import { demoBadge, el, errorNotice, field, formatBytes, notice, section, select, when } from "../dom.js";

const ACTIVE = new Set(["queued", "processing"]);

export async function render(root) {
  const machines = await api.machines();
  const machine = select(machines.map((m) => [m.name, m.name]), machines[0]?.name, { id: "up-machine", name: "machine" });
  const axis = el("select", { id: "up-axis", name: "axis" });
  const fillAxes = () => {
    const m = machines.find((x) => x.name === machine.value);
    axis.replaceChildren(el("option", { value: "" }, "(from the file)"), ...(m?.axes || []).map((a) => el("option", { value: a.name }, a.name)));
  };
  machine.addEventListener("change", fillAxes);
  fillAxes();
  const direction = select([["", "(unknown)"], ["+", "+"], ["-", "−"]], "", { id: "up-direction", name: "direction" });
  const feed = el("input", { id: "up-feed", name: "feed_mm_min", type: "number", min: "0", step: "any", placeholder: "e.g. 10000" });
  const recorded = el("input", { id: "up-recorded", name: "recorded_at", type: "datetime-local", step: "1" });
  const label = el("input", { id: "up-label", name: "label", type: "text", maxlength: "128" });
  const units = el("input", { id: "up-units", name: "units", type: "text", placeholder: "pos=mm,speed=mm/min (CSV traces)" });
  const rate = el("input", { id: "up-rate", name: "sample_rate_hz", type: "number", min: "0", step: "any", placeholder: "AE files without one" });
  const input = el("input", { id: "file-input", type: "file", multiple: true, class: "visually-hidden", "aria-label": "Choose files to upload" });
  const zone = el("div", { id: "drop-zone", class: "drop-zone", role: "button", tabindex: "0", "aria-describedby": "drop-help", "aria-label": "Drop files here or choose files" },
    el("strong", {}, "Drop trace or AE files here"), el("span", { id: "drop-help", class: "muted" }, " or press Enter / click to choose files (SINUMERIK XML, CSV, TiePie, .mat, .tdms, .tradb/.pridb, .wav, .npy)"));
  const fileList = el("ul", { id: "upload-progress", class: "upload-progress", "aria-live": "polite" });
  const queueBox = el("div", { id: "job-queue" });
  const tableBox = el("div", { id: "upload-list" });

  const meta = () => {
    const f = { machine: machine.value, axis: axis.value, direction: direction.value, feed_mm_min: feed.value, label: label.value, units: units.value, sample_rate_hz: rate.value };
    if (recorded.value) f.recorded_at = new Date(recorded.value).toISOString();
    return f;
  };
  const send = (files) => { for (const file of files) uploadOne(file, meta(), fileList, refresh); };
  zone.addEventListener("click", () => input.click());
  zone.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); input.click(); } });
  zone.addEventListener("dragover", (e) => { e.preventDefault(); zone.classList.add("over"); });
  zone.addEventListener("dragleave", () => zone.classList.remove("over"));
  zone.addEventListener("drop", (e) => { e.preventDefault(); zone.classList.remove("over"); send([...e.dataTransfer.files]); });
  input.addEventListener("change", () => { send([...input.files]); input.value = ""; });

  root.append(
    section("Upload", "upload", el("form", { class: "inline-form", "aria-label": "Upload metadata", onsubmit: (e) => e.preventDefault() },
      field("Machine", machine), field("Axis", axis), field("Direction", direction), field("Feed (mm/min)", feed),
      field("Recorded at (local time)", recorded), field("Label", label), field("Units (CSV)", units), field("Sample rate (Hz)", rate)),
    zone, input, fileList),
    section("Processing queue", "queue", queueBox),
    section("Stored uploads", "stored", tableBox),
  );

  let timer = null;
  async function refresh() {
    const [jobs, uploads] = await Promise.all([optional(api.jobs({ limit: 50 })).catch(() => null), api.uploads({ limit: 200 })]);
    renderQueue(queueBox, jobs);
    if (!tableBox.querySelector(".edit-row")) renderUploads(tableBox, uploads, refresh);
    const busy = (jobs || []).some((j) => ACTIVE.has(j.status)) || uploads.some((u) => ACTIVE.has(u.status));
    clearTimeout(timer);
    timer = setTimeout(refresh, busy ? 1000 : 5000);
  }
  await refresh();
  return () => clearTimeout(timer);
}

function uploadOne(file, meta, list, refresh) {
  const bar = el("progress", { max: "1", value: "0", "aria-label": `upload progress of ${file.name}` });
  const text = el("span", { class: "muted" }, "sending…");
  const item = el("li", { class: "upload-item", "data-file": file.name }, el("span", { class: "file" }, `${file.name} (${formatBytes(file.size)})`), bar, text);
  list.prepend(item);
  const form = new FormData();
  for (const [k, v] of Object.entries(meta)) if (v) form.append(k, v);
  form.append("file", file, file.name);
  api.uploadFile(form, (f) => { bar.value = f; text.textContent = `${Math.round(100 * f)} %`; }).then(({ status, body }) => {
    if (status === 201 || status === 200) {
      bar.value = 1;
      item.classList.add("ok");
      item.dataset.uploadId = body.id;
      text.replaceChildren(`stored as upload #${body.id} (${body.kind}, ${body.status})${status === 200 ? " — the same content was stored before" : ""} `);
      refresh();
    } else {
      item.classList.add("rejected");
      const where = body.field ? ` [${body.field}]` : "";
      text.replaceChildren(el("span", { class: "error", role: "alert" }, `rejected (${status})${where}: ${body.detail || "no message"}`));
    }
  });
}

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

function renderUploads(box, uploads, refresh) {
  if (!uploads.length) { box.replaceChildren(notice("No uploads yet.")); return; }
  const rows = uploads.map((u) => {
    const file = el("td", {}, el("a", { href: urls.uploadContent(u.id) }, u.original_filename || `upload-${u.id}`));
    if (u.is_demo) file.append(" ", demoBadge());
    const view = u.kind.includes("trace") && u.axis ? urls.axisView(u.machine, u.axis, u.id) : urls.aeView(u.id);
    const actions = el("td", {}, el("a", { href: view }, "open"));
    if (u.status === "failed") actions.append(" ", el("button", { type: "button", class: "small", onclick: async () => { await api.retry(u.id).catch(() => null); refresh(); } }, `Retry ${u.id}`));
    actions.append(" ", el("button", { type: "button", class: "small", "aria-label": `Edit metadata of upload ${u.id}`, onclick: (e) => editRow(e.target.closest("tr"), u, refresh) }, "edit"));
    return el("tr", { "data-upload": u.id },
      el("td", {}, u.id), el("td", {}, when(u.received_at)), el("td", {}, when(u.recorded_at)), el("td", {}, u.machine), el("td", {}, u.axis ?? "–"),
      el("td", {}, u.direction ?? "–"), el("td", {}, u.feed_mm_min ?? "–"), el("td", {}, u.kind), file, el("td", {}, formatBytes(u.size_bytes)),
      el("td", { class: `status-${u.status}` }, u.status, u.error ? el("div", { class: "error small" }, u.error) : null), el("td", {}, u.label || ""), actions);
  });
  box.replaceChildren(el("div", { class: "scroll" }, el("table", { id: "stored-uploads" },
    el("thead", {}, el("tr", {}, ["#", "Received", "Recorded", "Machine", "Axis", "Dir.", "Feed (mm/min)", "Kind", "File", "Size", "Status", "Label", ""].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, rows))));
}

function editRow(row, u, refresh) {
  const dir = select([["", "(unknown)"], ["+", "+"], ["-", "−"]], u.direction ?? "", {});
  const feed = el("input", { type: "number", step: "any", value: u.feed_mm_min ?? "" });
  const label = el("input", { type: "text", value: u.label ?? "" });
  const msg = el("span", {});
  const save = el("button", { type: "submit" }, "Save");
  const form = el("form", { class: "inline-form", "aria-label": `Metadata of upload ${u.id}` }, field("Direction", dir), field("Feed (mm/min)", feed), field("Label", label), save, msg);
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    try {
      await api.editUpload(u.id, { direction: dir.value || null, feed_mm_min: feed.value ? Number(feed.value) : null, label: label.value });
      form.closest("tr").remove();
      refresh();
    } catch (err) {
      msg.replaceChildren(errorNotice(err, "Editing metadata"));
    }
  });
  row.after(el("tr", { class: "edit-row" }, el("td", { colspan: 13 }, form)));
}
