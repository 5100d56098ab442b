import { api } from "./api.js";
import { uploadsTimeline } from "./charts.js";

const el = (tag, attrs = {}, ...children) => {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  for (const c of children) node.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return node;
};
const demoBadge = () => el("span", { class: "badge demo", title: "generated, not measured" }, "demo data");

function formatBytes(n) {
  const units = ["B", "KiB", "MiB", "GiB"];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) { n /= 1024; i += 1; }
  return `${n.toFixed(i ? 1 : 0)} ${units[i]}`;
}

function renderMachines(machines) {
  const root = document.getElementById("machine-list");
  root.replaceChildren();
  if (!machines.length) {
    root.append(el("p", { class: "muted" }, "No machines yet. Start with --demo for the GEISS demo machine."));
    return;
  }
  for (const m of machines) {
    const title = el("h3", {}, `${m.name} `);
    if (m.is_demo) title.append(demoBadge());
    const table = el("table", { class: "axes", "data-machine": m.name },
      el("thead", {}, el("tr", {}, ...["Axis", "Kind", "Role", "Travel", "Drive"].map((h) => el("th", {}, h)))));
    const body = el("tbody");
    for (const a of m.axes) {
      body.append(el("tr", { "data-axis": a.name },
        el("td", {}, a.name), el("td", {}, a.kind), el("td", {}, a.role),
        el("td", {}, `${a.travel_min} … ${a.travel_max} ${a.travel_unit}`), el("td", {}, a.drive)));
    }
    table.append(body);
    root.append(el("div", { class: "machine" }, title, el("p", { class: "muted" }, `${m.control} — ${m.description}`), table));
  }
}

function renderUploads(uploads) {
  const body = document.querySelector("#upload-table tbody");
  body.replaceChildren();
  if (!uploads.length) {
    body.append(el("tr", {}, el("td", { colspan: 10, class: "muted" }, "No uploads yet.")));
    return;
  }
  for (const u of uploads) {
    const file = el("td", {}, el("a", { href: api.uploadContentUrl(u.id) }, u.original_filename || `upload-${u.id}`));
    if (u.is_demo) file.append(" ", demoBadge());
    body.append(el("tr", { "data-upload": u.id },
      el("td", {}, u.id), el("td", {}, new Date(u.received_at).toLocaleString()),
      el("td", {}, u.machine), el("td", {}, u.axis ?? "–"), el("td", {}, u.direction ?? "–"),
      el("td", {}, u.feed_mm_min ?? "–"), el("td", {}, u.kind), file,
      el("td", {}, formatBytes(u.size_bytes)), el("td", {}, u.status)));
  }
}

async function main() {
  const health = document.getElementById("health");
  api.health()
    .then((h) => { health.textContent = `service ${h.status}, database ${h.database}, v${h.version}`; health.className = "health ok"; })
    .catch((e) => { health.textContent = `service unreachable: ${e.message}`; health.className = "health bad"; });
  const [machines, uploads] = await Promise.all([api.machines(), api.uploads()]);
  renderMachines(machines);
  renderUploads(uploads);
  const { data, layout } = uploadsTimeline(uploads);
  await window.Plotly.newPlot("uploads-chart", data, layout, { responsive: true, displaylogo: false });
  document.body.dataset.ready = "true";
}

main().catch((e) => {
  document.getElementById("machine-list").replaceChildren(el("p", { class: "health bad" }, `Could not load: ${e.message}`));
});
