// Alarms: list, acknowledge / clear, explanation with links to the triggering samples.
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
      el("thead", {}, el("tr", {}, ["#", "Raised", "Machine", "Axis", "Severity", "Rule", "State", "Explanation", "Triggered by", ""].map((h) => el("th", { scope: "col" }, h)))),
      el("tbody", {}, alarms.map((a) => el("tr", { "data-alarm": a.id, class: `severity-${a.severity ?? ""}` },
        el("td", {}, a.id), el("td", {}, when(a.raised_at || a.created_at)), el("td", {}, a.machine ?? "–"), el("td", {}, a.axis ?? "–"),
        el("td", {}, a.severity ?? "–"), el("td", {}, a.rule ?? a.kind ?? "–"), el("td", {}, a.state ?? a.status ?? "–"),
        el("td", {}, a.explanation ?? a.message ?? "", a.sensor_doubtful ? el("div", { class: "error small" }, "sensor or coupling doubtful") : null),
        el("td", {}, triggers(a)),
        el("td", {}, button(`Acknowledge alarm ${a.id}`, "Acknowledge", () => api.ackAlarm(a.id)), " ", button(`Clear alarm ${a.id}`, "Clear", () => api.clearAlarm(a.id))))))));
  };
  const button = (aria, text, fn) => el("button", { type: "button", class: "small", "aria-label": aria, onclick: async () => {
    try { await fn(); await load(); } catch (e) { msg.replaceChildren(errorNotice(e, text)); }
  } }, text);
  await load();
}

function triggers(a) {
  const list = a.triggers || a.evidence || (a.upload_id ? [{ upload_id: a.upload_id, record: a.record }] : []);
  if (!list.length) return "–";
  return el("ul", { class: "plain" }, list.slice(0, 10).map((t) => el("li", {},
    el("a", { href: t.kind === "trace" || t.signal ? urls.axisView(a.machine, a.axis, t.upload_id) : urls.aeView(t.upload_id, t.record) },
      `upload ${t.upload_id}${t.record !== undefined && t.record !== null ? ` record ${t.record}` : ""}`))));
}
