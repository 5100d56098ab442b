// AE view: waveform (raw, filtered, envelope), spectrum with band energies, hits, features,
// the RMS / energy trend with baseline and x2 / x3 / x5 bands, the axis health with the load
// factor's uncertainty budget and the "normal work" rule, AE along the screw.
import { api, optional, urls } from "../api.js";
import { aeAlongScrew, interp, spectrumChart, trendChart, waveformChart } from "../charts.js";
import { el, entitled, errorNotice, field, healthBadge, notice, num, section, select, table, todo } from "../dom.js";
import { kindLabel, unitLabel } from "../format.js";
import { chart } from "../plot.js";

const AE_KINDS = ["tiepie", "mat", "tdms", "tradb", "pridb", "wav", "npy", "ae"];
const isAE = (u) => !u.kind.includes("trace") && AE_KINDS.some((k) => u.kind.includes(k));
const FEATURES = [["rms", "V"], ["energy", "V² s"], ["energy_eu", "eu"], ["max", "V"], ["p2p", "V"], ["std", "V"], ["skewness", "1"], ["kurtosis", "1 (excess)"], ["asl", "dB_AE"], ["signal_strength", "V s"], ["max_rate", "V/s"], ["threshold", "V"]];

export async function render(root, ctx) {
  const uploads = (await api.uploads({ limit: 500 })).filter(isAE);
  if (!uploads.length) { root.append(todo("No AE captures uploaded yet:", "#/uploads", "upload an AE capture", " (TiePie CSV, MATLAB .mat, NI TDMS, Vallen .tradb/.pridb, WAV or NumPy .npy) with its machine, axis, direction and feed.")); return; }
  const upload = uploads.find((u) => u.id === Number(ctx.query.upload)) || uploads[0];
  const record = Number(ctx.query.record) || 0;
  const x0Mm = ctx.query.x0_mm !== undefined && ctx.query.x0_mm !== "" && Number.isFinite(Number(ctx.query.x0_mm)) ? Number(ctx.query.x0_mm) : null;
  const pick = select(uploads.map((u) => [u.id, `#${u.id} ${u.machine} ${u.axis ?? ""} ${u.direction ?? ""} ${u.feed_mm_min ?? "?"} mm/min — ${u.original_filename} (${kindLabel(u.kind)})`]), upload.id, { id: "ae-upload" });
  pick.addEventListener("change", () => { window.location.hash = urls.aeView(pick.value); });
  const recPick = entitled(el("select", { id: "ae-record" }));
  recPick.addEventListener("change", () => { window.location.hash = urls.aeView(upload.id, recPick.value, x0Input.value); });
  // Where the nut was when the record started (not in the file): makes positions absolute.
  const x0Input = el("input", { id: "ae-x0", type: "number", step: "any", value: x0Mm ?? "", placeholder: "unknown" });
  x0Input.addEventListener("change", () => { window.location.hash = urls.aeView(upload.id, recPick.value || record, x0Input.value); });
  const show3d = el("button", { type: "button", id: "ae-3d", disabled: true }, "Show hits in 3D");
  const msg = el("div", { "aria-live": "polite" });
  root.append(el("div", { class: "toolbar" }, el("h2", {}, "Acoustic emission"), field("Capture", pick), field("Record", recPick), field("Record start on the stroke (mm)", x0Input), show3d), msg);

  const wave = chart("waveform-chart", "AE waveform raw, filtered and envelope");
  const spec = chart("spectrum-chart", "AE spectrum and band energies");
  const along = chart("ae-position-chart", "AE along the screw");
  const trend = chart("trend-chart", "AE RMS trend with baseline and thresholds");
  const boxes = { wave: el("div", {}, wave.node), spec: el("div", {}, spec.node), hits: el("div", { id: "hit-table" }), feats: el("div", { id: "feature-table" }), along: el("div", {}, along.node), trend: el("div", {}, trend.node), health: el("div", { id: "ae-health" }) };
  const trendFeature = select([["rms", "RMS (V)"], ["energy", "energy (V² s)"]], "rms", { id: "trend-feature" });
  const trendDir = select([["", "both directions"], ["+", "+"], ["-", "−"]], upload.direction ?? "", { id: "trend-direction" });
  root.append(
    section("Waveform", "ae-waveform", boxes.wave),
    section("Spectrum and band energies", "ae-spectrum", boxes.spec),
    section("Hits", "ae-hits", boxes.hits),
    section("Features", "ae-features", boxes.feats),
    section(`Trend of ${upload.machine} ${upload.axis ?? ""}`, "ae-trend", el("div", { class: "inline-form" }, field("Feature", trendFeature), field("Direction", trendDir)), boxes.health, boxes.trend),
    section("AE along the screw", "ae-along", boxes.along),
  );

  const features = await optional(api.features(upload.id)).catch((e) => { msg.replaceChildren(errorNotice(e, "Features")); return null; });
  const records = features?.records || [];
  recPick.replaceChildren(...(records.length ? records : [{ index: 0 }]).map((r) => el("option", { value: r.index, selected: r.index === record }, `record ${r.index}${r.channel ? ` (${r.channel})` : ""}`)));
  const rec = records.find((r) => r.index === record) || records[0];
  if (!features) {
    const why = upload.status === "done" ? "" : ` (upload status: ${upload.status}${upload.error ? ` — ${upload.error}` : ""})`;
    boxes.hits.replaceChildren(notice(`No features yet${why}.`));
    boxes.feats.replaceChildren(notice(`No features yet${why}.`));
  } else {
    boxes.hits.replaceChildren(hitTable(rec));
    boxes.feats.replaceChildren(featureTable(rec, features.units));
  }

  const drawTrend = async () => {
    if (!upload.axis) { boxes.trend.replaceChildren(todo("This capture names no axis, so it belongs to no trend:", "#/uploads", "set its axis in Uploads → edit", ".")); return; }
    try {
      const tr = await api.trends(upload.machine, upload.axis, { feature: trendFeature.value, direction: trendDir.value });
      await trend.draw(trendChart(tr, trendFeature.value, trendFeature.value === "rms" ? "V" : "V² s"));
    } catch (e) {
      boxes.trend.replaceChildren(errorNotice(e, "Trend"), trend.node);
      trend.plot.hidden = true;
    }
  };
  trendFeature.addEventListener("change", drawTrend);
  trendDir.addEventListener("change", drawTrend);

  const drawHealth = async () => {
    if (!upload.axis) return;
    const h = await optional(api.axisHealth(upload.machine, upload.axis)).catch(() => null);
    if (!h) { boxes.health.replaceChildren(notice("Health class and exceedance probability: no data yet — they need a baseline from healthy captures of this axis at its feed and direction.")); return; }
    boxes.health.replaceChildren(...healthSummary(h));
  };

  await Promise.all([
    api.waveform(upload.id, rec?.index ?? record, 4000).then(async (w) => {
      await wave.draw(waveformChart(w));
      // Zoom asks the server for the visible window (ms on screen, s in the API).
      wave.onZoom(async (lo, hi) => {
        const t0 = performance.now();
        const win = lo === null ? {} : { tMin: lo / 1e3, tMax: hi / 1e3 };
        const spec = waveformChart(await api.waveform(upload.id, rec?.index ?? record, 4000, win));
        if (lo !== null) spec.layout.xaxis = { ...spec.layout.xaxis, range: [lo, hi] };
        await wave.draw(spec);
        wave.plot.dataset.refetchMs = String(Math.round(performance.now() - t0));
      });
    }).catch((e) => boxes.wave.replaceChildren(errorNotice(e, "Waveform"))),
    api.spectrum(upload.id, rec?.index ?? record).then((s) => spec.draw(spectrumChart(s))).catch((e) => boxes.spec.replaceChildren(errorNotice(e, "Spectrum"))),
    // The nut's position needs the upload's direction and feed: without them, say so.
    (upload.direction && upload.feed_mm_min
      ? api.aePosition(upload.id, rec?.index ?? record, x0Mm === null ? null : x0Mm / 1e3).then(async (p) => {
        await along.draw(aeAlongScrew(p, rec?.hits || []));
        enable3d(show3d, upload, p, rec?.hits || [], msg);
      }).catch((e) => boxes.along.replaceChildren(errorNotice(e, "AE along the screw")))
      : Promise.resolve(boxes.along.replaceChildren(notice(
        "This upload has no direction and feed: the nut position along the screw is unknown "
        + "(set them in Uploads → edit).", "muted")))),
    drawTrend(),
    drawHealth(),
  ]);
}

const pct = (p) => (p === undefined || p === null ? "–" : `${num(100 * p, 3)} %`);

/**
 * The axis's newest assessed record: class, load factor with its 95 % interval, exceedance
 * probabilities, the thesis's "normal work" rule, and the load factor's GUM budget table.
 */
export function healthSummary(h) {
  const lf = h.load_factor;
  const p = lf?.p_exceed || {};
  const interval = lf?.interval_95 ? ` · 95 % interval ${num(lf.interval_95[0], 3)} … ${num(lf.interval_95[1], 3)} (k = ${num(lf.coverage_factor, 3)})` : "";
  const out = [el("p", {}, "class ", healthBadge(h.class), ` · load factor ${num(lf?.value, 3)} ± ${num(lf?.u, 2)} (standard uncertainty)${interval} · P(> 2x) ${pct(p["2x"])}, P(> 3x) ${pct(p["3x"])}, P(> 5x) ${pct(p["5x"])}`)];
  const w = h.normal_work;
  if (w) {
    const why = w.reasons?.length ? ` — ${w.reasons.join("; ")}` : "";
    out.push(el("p", { id: "normal-work", "data-state": w.state }, el("strong", {}, `Normal work: ${w.state}`), why,
      el("small", { class: "muted" }, ` (feed ≤ ${num(w.limits.feed_mm_min)} mm/min and AE ≤ ${num(w.limits.load_factor)}x baseline, ${w.source.split(":")[0]}; ${w.counts.normal} normal, ${w.counts.flagged} flagged, ${w.counts.unknown} unknown records)`)));
  }
  if (lf?.budget) out.push(budgetTable(lf.budget, lf));
  return out;
}

/** The load factor's uncertainty budget (GUM H.1 layout): one row per input, then the total. */
export function budgetTable(b, lf = {}) {
  const unitOf = (r) => (r.unit === "1" ? "" : ` 1/${r.unit}`);  // dimensionless: no unit
  const dof = (v) => (v === null ? "∞" : v > 1000 ? "> 1000" : num(v, 3));
  const rows = table([
    { label: "input", value: (r) => r.name }, { label: "symbol", value: (r) => r.symbol },
    { label: "estimate", value: (r) => `${num(r.value, 4)} ${r.unit === "1" ? "" : r.unit}` },
    { label: "u(xᵢ)", value: (r) => num(r.u, 3) },
    { label: "sensitivity cᵢ", value: (r) => `${num(r.sensitivity, 3)}${unitOf(r)}` },
    { label: "contribution |cᵢ|·u(xᵢ)", value: (r) => num(r.contribution, 3) },
    { label: "share of u²", value: (r) => pct(r.share) }, { label: "dof", value: (r) => dof(r.dof) },
    { label: "type", value: (r) => r.kind }, { label: "source", value: (r) => r.source },
  ], b.rows, { class: "metrics", id: "lf-budget", rowAttrs: (r) => ({ "data-symbol": r.symbol }) });
  const where = lf.upload_id !== undefined ? ` of record ${lf.record} of upload #${lf.upload_id}` : "";
  return el("div", { id: "lf-budget-box" },
    el("h3", {}, `Uncertainty budget of the load factor${where}`), rows,
    el("p", { id: "lf-budget-total" }, `combined u = ${num(b.u, 3)} (${pct(b.u_rel)}), ν_eff = ${dof(b.dof)}, k = ${num(b.coverage_factor, 3)}, ${num(100 * b.confidence, 3)} % interval ${num(b.interval[0], 3)} … ${num(b.interval[1], 3)}`),
    el("small", { class: "muted" }, b.law));
}

function hitTable(rec) {
  const hits = rec?.hits || [];
  if (!hits.length) return notice("No hits above the threshold in this record: a quiet record (try another record, or a capture of a worn run).");
  return table([
    { label: "#", value: (h) => hits.indexOf(h) + 1 },
    { label: "arrival (ms)", value: (h) => num(h.arrival_s * 1e3) }, { label: "amplitude (mV)", value: (h) => num(h.amplitude_v * 1e3) },
    { label: "amplitude (dB_AE)", value: (h) => num(h.amplitude_db, 3) }, { label: "rise time (µs)", value: (h) => num(h.rise_time_s * 1e6) },
    { label: "duration (µs)", value: (h) => num(h.duration_s * 1e6) }, { label: "counts", value: (h) => h.counts ?? "–" },
    { label: "energy (V² s)", value: (h) => num(h.energy) },
  ], hits.slice(0, 500), { class: "metrics" });
}

function featureTable(rec, units) {
  if (!rec) return notice("This capture has no records: its features job may still run (see Uploads), or the file held no waveform.");
  return table([{ label: "feature", value: ([k]) => k }, { label: "value", value: ([k]) => num(rec[k]) }, { label: "unit", value: ([k, u]) => unitLabel(units?.[k] || u) }],
    FEATURES.filter(([k]) => k in rec), { class: "metrics" });
}

/**
 * Place the record's motion and hits on the 3D scene at the nut positions on the stroke:
 * from the record's start position when it was given, else from an assumed start.
 */
function enable3d(button, upload, pos, hits, msg) {
  if (!upload.axis || !["X", "Y1", "Y2", "Z"].includes(upload.axis) || !pos.t?.length) return;
  button.disabled = false;
  button.addEventListener("click", async () => {
    const known = pos.x0_m !== null && pos.x0_m !== undefined;
    // Unknown start: 0.1 m in from the end the run starts at (chosen, said on screen).
    const [lo, hi] = pos.travel_m || [0, 1.5];
    const start = known ? 0 : (upload.direction === "-" ? hi - 0.1 : lo + 0.1);
    const x = pos.x_m.map((v) => start + v);
    const ae_hits = hits.slice(0, 500).map((h) => ({ axis: upload.axis, position_m: interp(h.arrival_s, pos.t, x), t_s: h.arrival_s, amplitude_db: h.amplitude_db }));
    try {
      await api.viewerAnimation({ label: `AE upload ${upload.id}`, t_s: pos.t, axes: { [upload.axis]: x }, ae_hits });
      const where = known ? "" : ` The record's start position is unknown: assumed ${num(start * 1e3)} mm (enter it above to place the hits exactly).`;
      msg.replaceChildren(notice(`Shown in the 3D view with ${ae_hits.length} hits.${where} `), el("a", { href: "#/3d" }, "Open the 3D view"));
    } catch (e) {
      msg.replaceChildren(errorNotice(e, "3D view"));
    }
  });
}
