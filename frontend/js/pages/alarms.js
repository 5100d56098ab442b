// Alarms: list, acknowledge / clear, explanation (likely causes), and the evidence: which
// upload raised it (linked to the axis view with that trace selected, or to the AE record),
// recorded when, and the other uploads and parameter sets the rule compared.
import { api, urls } from "../api.js";
import { el, errorNotice, notice, section, when } from "../dom.js";

export async function render(root) {
  const box = el("div", { id: "alarm-list" });
  const msg = el("div", { "aria-live": "polite" });
  root.append(section("Alarms", "alarms", msg, box));
  const load = async () => {
    let alarms, uploads;
    try {
      // the uploads give the evidence its file names and recording times
      [alarms, uploads] = await Promise.all([api.alarms(), api.uploads({ limit: 1000 }).catch(() => [])]);
    } catch (e) {
      box.replaceChildren(e.notAvailable ? notice("Alarms: not available yet on this server (GET /api/v1/alarms answered 404).") : errorNotice(e, "Alarms"));
      return;
    }
    if (!alarms.length) { box.replaceChildren(notice("No alarms.")); return; }
    const byId = new Map(uploads.map((u) => [u.id, u]));
    box.replaceChildren(el("table", { id: "alarm-table" },
      el("thead", {}, el("tr", {}, ["#", "Raised", "Axis", "Severity", "Source", "Status", "What and why", "Evidence", ""].map((h) => el("th", { scope: "col" }, h)))),
      el("tbody", {}, alarms.map((a) => {
        const status = a.status ?? a.state ?? "–";
        return el("tr", { "data-alarm": a.id, class: `severity-${a.severity ?? ""}` },
          el("td", {}, a.id), el("td", {}, when(a.raised_at || a.created_at)), el("td", {}, `${a.machine ?? ""} ${a.axis ?? ""}`),
          el("td", { class: `severity ${a.severity ?? ""}` }, a.severity ?? "–"), el("td", {}, a.source ?? a.rule ?? "–"),
          el("td", {}, status, a.acknowledged_at ? el("div", { class: "muted small" }, `ack. ${when(a.acknowledged_at)}${a.acknowledged_by ? ` by ${a.acknowledged_by}` : ""}`) : null),
          el("td", {}, el("div", {}, a.message ?? ""), explanation(a.explanation), a.sensor_doubtful ? el("div", { class: "error small" }, "sensor or coupling doubtful: check the sensor first") : null),
          el("td", {}, evidence(a, byId)),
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

/** What raised the alarm, from its explanation: the raising upload first (AE: the newest
 * triggering record; residual: the newest upload over the limit; drift: the fit that moved),
 * then the rest of the evidence. */
export function evidence(a, byId = new Map()) {
  const x = a.explanation && typeof a.explanation === "object" ? a.explanation : {};
  const records = x.records || [];
  // residual: [{upload_id, rms}]; drift: [reference upload, raising upload]
  const ids = (x.uploads || (a.upload_id ? [a.upload_id] : [])).map((u) => (typeof u === "object" && u ? u.upload_id : u));
  const traceLink = (id) => urls.axisView(a.machine, a.axis, id);
  const label = (id) => {
    const u = byId.get(id);
    return u ? `upload ${id} — ${u.original_filename || "no file name"}, recorded ${when(u.recorded_at || u.received_at)}` : `upload ${id}`;
  };
  const items = [];
  const last = records.length ? records[records.length - 1] : null;
  if (last) {
    items.push(el("li", { class: "raised-by" }, "raised by ",
      el("a", { href: urls.aeView(last.upload_id, last.record), "data-upload": last.upload_id }, `${label(last.upload_id)}, record ${last.record}`),
      last.time ? el("span", { class: "muted" }, ` (record taken ${when(last.time)})`) : null));
    for (const r of records.slice(0, -1)) {
      items.push(el("li", {}, el("a", { href: urls.aeView(r.upload_id, r.record) }, `${label(r.upload_id)}, record ${r.record}`)));
    }
  } else if (ids.length) {
    const raising = ids[ids.length - 1];
    items.push(el("li", { class: "raised-by" }, "raised by ", el("a", { href: traceLink(raising), "data-upload": raising }, label(raising))));
    ids.slice(0, -1).forEach((id) => {
      const role = x.parameter_sets ? "reference: " : "";
      items.push(el("li", {}, role, el("a", { href: traceLink(id) }, label(id))));
    });
  }
  if (x.parameter_sets?.length) items.push(el("li", {}, el("a", { href: urls.paramsView(a.machine, a.axis) }, `parameter sets ${x.parameter_sets.join(", ")}`)));
  return items.length ? el("ul", { class: "plain" }, items) : "–";
}
