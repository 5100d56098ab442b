// Fleet / machine overview: every axis with health, alarms, its two lives (ISO 3408-5 fatigue
// life; the wear forecast from the AE trend to 5x), last upload (a failed or refused one in
// plain sight, with its reason and where to fix it).
import { api, optional, urls } from "../api.js";
import { uploadsTimeline } from "../charts.js";
import { demoBadge, el, formatBytes, healthBadge, notice, num, section, when } from "../dom.js";
import { chart } from "../plot.js";
import { kindLabel } from "../format.js";
import { FATIGUE_MEANS, WEAR_MEANS, fatigueSummary, wearSummary } from "./axis.js";

export async function render(root) {
  const machineList = el("div", { id: "machine-list" }, el("p", { class: "muted" }, "Loading…"));
  const timeline = chart("uploads-chart", "Uploads over time");
  const uploadTable = el("table", { id: "upload-table" },
    el("thead", {}, el("tr", {}, ["#", "Received", "Machine", "Axis", "Dir.", "Feed (mm/min)", "Kind", "File", "Size", "Status"].map((h) => el("th", { scope: "col" }, h)))),
    el("tbody", {}, el("tr", {}, el("td", { colspan: 10, class: "muted" }, "Loading…"))));
  root.append(
    section("Machines", "machines", machineList),
    section("Uploads over time", "activity", timeline.node),
    section("Recent uploads", "uploads", uploadTable, el("p", {}, el("a", { href: "#/uploads" }, "All uploads and the processing queue →"))),
  );
  const [machines, uploads, alarms, templates] = await Promise.all([api.machines(), api.uploads({ limit: 200 }), optional(api.alarms()).catch(() => null), optional(api.driveTemplates()).catch(() => null)]);
  // The drive column: the axis's description, else its drive template's title.
  const titles = Object.fromEntries((templates || []).map((t) => [t.name, t.title]));
  await renderMachines(machineList, machines, uploads, alarms, (a) => a.description || titles[a.drive] || a.drive || "–");
  renderUploads(uploadTable, uploads.slice(0, 20));
  await timeline.draw(uploadsTimeline(uploads));
}

async function renderMachines(root, machines, uploads, alarms, driveText) {
  root.replaceChildren();
  if (!machines.length) {
    root.append(notice("No machines yet: add one on the Machines page (its axes, drive template and travel), or start the server with --demo for the GEISS demo machine.", "muted"),
      el("p", {}, el("a", { href: "#/machines" }, "Add a machine →")));
    return;
  }
  let healthMissing = false;
  for (const m of machines) {
    const [healths, refusals] = await Promise.all([
      Promise.all(m.axes.map((a) => optional(api.axisHealth(m.name, a.name)).catch(() => null))),
      api.refusals({ machine: m.name, limit: 50 }).catch(() => []),
    ]);
    const title = el("h3", {}, `${m.name} `);
    if (m.is_demo) title.append(demoBadge());
    const rows = m.axes.map((a, i) => {
      const h = healths[i];
      if (!h) healthMissing = true;
      const last = uploads.find((u) => u.machine === m.name && u.axis === a.name);
      const active = Array.isArray(alarms) ? alarms.filter((x) => x.machine === m.name && x.axis === a.name && (x.status ?? x.state) !== "cleared") : null;
      return el("tr", { "data-axis": a.name },
        el("th", { scope: "row" }, el("a", { href: urls.axisView(m.name, a.name, last?.kind?.includes("trace") ? last.id : undefined) }, a.name)),
        el("td", {}, a.kind), el("td", {}, a.role),
        el("td", {}, a.travel_min === null ? "unknown" : `${a.travel_min} … ${a.travel_max} ${a.travel_unit}`),
        el("td", {}, h ? healthBadge(h.class) : el("span", { class: "muted", title: "health endpoint not available yet" }, "–")),
        el("td", {}, h?.load_factor ? `${num(h.load_factor.value, 3)} ± ${num(h.load_factor.u, 2)}` : "–"),
        el("td", {}, active === null ? (h?.alarms ? String(h.alarms.length) : "–") : active.length ? el("a", { href: "#/alarms" }, String(active.length)) : "0"),
        el("td", { class: "fatigue-life" }, h ? fatigueSummary(h.life?.fatigue) : "–"),
        el("td", { class: "wear-forecast" }, h ? wearSummary(h.life?.wear_forecast) : "–"),
        el("td", { class: "last-upload" }, lastUpload(m.name, a.name, last, newestRefusal(refusals, a.name, last))),
        el("td", {}, driveText(a)));
    });
    const heads = ["Axis", "Kind", "Role", "Travel", "Health", "Load factor", "Active alarms", "Fatigue life (ISO 3408-5)", "Wear forecast (AE to 5x)", "Last upload", "Drive"];
    const tips = { "Fatigue life (ISO 3408-5)": FATIGUE_MEANS, "Wear forecast (AE to 5x)": WEAR_MEANS };
    const table = el("table", { class: "axes", "data-machine": m.name },
      el("thead", {}, el("tr", {}, heads.map((h) => el("th", { scope: "col", title: tips[h] }, h)))),
      el("tbody", {}, rows));
    const newest = uploads.find((u) => u.machine === m.name);
    const loose = newestRefusal(refusals, null, newest);
    root.append(el("div", { class: "machine" }, title, el("p", { class: "muted" }, `${m.control} — ${m.description}`),
      loose ? el("p", { class: "last-refused small" }, `Last upload to ${m.name} refused (${when(loose.at)}, ${loose.filename || "no file name"}): ${loose.message} — `, el("a", { href: "#/uploads" }, "upload page")) : null,
      el("div", { class: "scroll" }, table)));
  }
  root.append(lifeLegend());
  if (healthMissing) root.append(el("p", { class: "notice muted", role: "status" }, "Health, life and RUL: no data yet for some axes (the health API answered 404)."));
}

/** The newest refusal of `axis` (null: refusals naming no axis) newer than the stored `last`. */
function newestRefusal(refusals, axis, last) {
  const r = refusals.find((x) => (x.axis ?? null) === axis);
  return r && (!last || new Date(r.at) > new Date(last.received_at)) ? r : null;
}

/** The "Last upload" cell: a link to it; a failure with its reason and an edit link; a refusal. */
function lastUpload(machine, axis, last, refusal) {
  if (refusal) {
    return el("span", { class: "last-refused" }, `refused: ${refusal.message}`,
      el("span", { class: "reason muted" }, `${when(refusal.at)}, ${refusal.filename || "no file name"} — `, el("a", { href: "#/uploads" }, "upload page")));
  }
  if (!last) return "–";
  const link = el("a", { href: last.kind.includes("trace") ? urls.axisView(machine, axis, last.id) : urls.aeView(last.id) }, `#${last.id} ${when(last.recorded_at || last.received_at)}`);
  if (last.status !== "failed") return link;
  return el("span", { class: "last-failed" }, link, " failed",
    el("span", { class: "reason" }, last.error || "no reason given", " — ", el("a", { href: urls.uploadEdit(last.id), "aria-label": `edit upload ${last.id}` }, "edit")));
}

function renderUploads(table, uploads) {
  const body = table.querySelector("tbody");
  body.replaceChildren();
  if (!uploads.length) {
    body.append(el("tr", {}, el("td", { colspan: 10, class: "muted" }, "No uploads yet: ", el("a", { href: "#/uploads" }, "upload a SINUMERIK trace or an AE capture"), " of an axis to see it here.")));
    return;
  }
  for (const u of uploads) {
    const file = el("td", {}, el("a", { href: urls.uploadContent(u.id) }, u.original_filename || `upload-${u.id}`));
    if (u.is_demo) file.append(" ", demoBadge());
    const view = u.kind.includes("trace") && u.axis ? urls.axisView(u.machine, u.axis, u.id) : urls.aeView(u.id);
    body.append(el("tr", { "data-upload": u.id },
      el("td", {}, el("a", { href: view, "aria-label": `open upload ${u.id}` }, u.id)), el("td", {}, when(u.received_at)),
      el("td", {}, u.machine), el("td", {}, u.axis ?? "–"), el("td", {}, u.direction ?? "–"),
      el("td", {}, u.feed_mm_min ?? "–"), el("td", { title: u.kind }, kindLabel(u.kind)), file,
      el("td", {}, formatBytes(u.size_bytes)), el("td", { class: `status-${u.status}` }, u.status)));
  }
}

/** The two lives side by side in the table are different quantities: say what each means. */
function lifeLegend() {
  return el("dl", { class: "life-legend", id: "life-legend" },
    el("dt", {}, "Fatigue life (ISO 3408-5, L10)"), el("dd", {}, capital(FATIGUE_MEANS)),
    el("dt", {}, "Wear forecast (AE to 5x)"), el("dd", {}, capital(WEAR_MEANS)));
}

function capital(text) {
  return `${text[0].toUpperCase()}${text.slice(1)}`;
}
