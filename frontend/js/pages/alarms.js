// Alarms: list, acknowledge / clear, explanation (likely causes) with links to the
// uploads and parameter sets that triggered it.
import { api, urls } from "../api.js";
import { el, errorNotice, notice, section, when } from "../dom.js";

export async function render(root) {
  const box = el("div", { id: "alarm-list" });
  const msg = el("div", { "aria-live": "polite" });
  root.append(section("Alarms", "alarms", msg, box));
  const load = async () => {
    let alarms;
    try {
      alarms = await api.alarms();
    } catch (e) {
      box.replaceChildren(e.notAvailable ? notice("Alarms: not available yet on this server (GET /api/v1/alarms answered 404).") : errorNotice(e, "Alarms"));
      return;
    }
    if (!alarms.length) { box.replaceChildren(notice("No alarms.")); return; }
    box.replaceChildren(el("table", { id: "alarm-table" },
      el("thead", {}, el("tr", {}, ["#", "Raised", "Axis", "Severity", "Source", "Status", "What and why", "Evidence", ""].map((h) => el("th", { scope: "col" }, h)))),
      el("tbody", {}, alarms.map((a) => {
        const status = a.status ?? a.state ?? "–";
        return el("tr", { "data-alarm": a.id, class: `severity-${a.severity ?? ""}` },
          el("td", {}, a.id), el("td", {}, when(a.raised_at || a.created_at)), el("td", {}, `${a.machine ?? ""} ${a.axis ?? ""}`),
          el("td", { class: `severity ${a.severity ?? ""}` }, a.severity ?? "–"), el("td", {}, a.source ?? a.rule ?? "–"),
          el("td", {}, status, a.acknowledged_at ? el("div", { class: "muted small" }, `ack. ${when(a.acknowledged_at)}${a.acknowledged_by ? ` by ${a.acknowledged_by}` : ""}`) : null),
          el("td", {}, el("div", {}, a.message ?? ""), explanation(a.explanation), a.sensor_doubtful ? el("div", { class: "error small" }, "sensor or coupling doubtful: check the sensor first") : null),
          el("td", {}, evidence(a)),
          el("td", {}, status === "active" ? button(`Acknowledge alarm ${a.id}`, "Acknowledge", () => api.ackAlarm(a.id)) : null, " ",
            status !== "cleared" ? button(`Clear alarm ${a.id}`, "Clear", () => api.clearAlarm(a.id)) : null));
      }))));
  };
  const button = (aria, text, fn) => el("button", { type: "button", class: "small", "aria-label": aria, onclick: async () => {
    try { await fn(); await load(); msg.replaceChildren(); } catch (e) { msg.replaceChildren(errorNotice(e, text)); }
  } }, text);
  await load();
}

function explanation(x) {
  if (!x || typeof x !== "object") return x ? el("div", { class: "muted" }, String(x)) : null;
  const causes = x.likely_causes || [];
  if (!causes.length) return null;
  return el("details", {}, el("summary", {}, `likely causes (${causes.length})`),
    el("ul", { class: "plain small" }, causes.map((c) => el("li", {}, `${c.component}: ${c.mode}`, c.detection ? el("span", { class: "muted" }, ` — seen in ${c.detection.join(", ")}`) : null))));
}

function evidence(a) {
  const x = a.explanation && typeof a.explanation === "object" ? a.explanation : {};
  const items = [];
  for (const id of x.uploads || (a.upload_id ? [a.upload_id] : [])) {
    items.push(el("li", {}, el("a", { href: x.records ? urls.aeView(id) : urls.axisView(a.machine, a.axis, id) }, `upload ${id}`)));
  }
  for (const r of x.records || []) {
    items.push(el("li", {}, el("a", { href: urls.aeView(r.upload_id, r.record) }, `upload ${r.upload_id} record ${r.record}`)));
  }
  if (x.parameter_sets?.length) items.push(el("li", {}, el("a", { href: urls.paramsView(a.machine, a.axis) }, `parameter sets ${x.parameter_sets.join(", ")}`)));
  return items.length ? el("ul", { class: "plain" }, items) : "–";
}
