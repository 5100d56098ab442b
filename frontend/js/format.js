// Numbers, kinds and units as a person reads them: every value at its precision (never
// "5.41e-8 %" or "0.1791337179005"), file formats and job kinds in words, unit symbols typeset.

/** `v` to `digits` significant digits, thousands grouped, no exponent between 1e-6 and 1e15. */
export function sig(v, digits = 3) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (typeof v !== "number") return String(v);
  if (v === 0) return "0";
  if (!Number.isFinite(v)) return v > 0 ? "∞" : "−∞";
  const a = Math.abs(v);
  if (a < 1e-6 || a >= 1e15) return v.toExponential(digits - 1).replace("e", " × 10^");
  return Number(v.toPrecision(digits)).toLocaleString("en-US", { maximumSignificantDigits: digits });
}

/** A fraction as a percentage at `digits` significant digits; below `floor` % "< floor %". */
export function percent(fraction, { digits = 3, floor = 0.01 } = {}) {
  if (fraction === null || fraction === undefined || Number.isNaN(fraction)) return "–";
  const p = 100 * fraction;
  if (p === 0) return "0 %";
  if (Math.abs(p) < floor) return `< ${floor} %`;
  return `${sig(p, digits)} %`;
}

const HOURS_PER_YEAR = 24 * 365.25;

/**
 * Hours at 3 significant digits; from two years on also in years of running around the
 * clock ("13,400,000 h, ≈ 1,530 years at 24 h a day"), so a rating life reads as what it is.
 */
export function hoursText(h, { years = true } = {}) {
  if (h === null || h === undefined || Number.isNaN(h)) return "–";
  if (h === 0) return "0 h";
  if (h < 0.01) return "< 0.01 h";
  const text = `${sig(h, 3)} h`;
  return years && h >= 2 * HOURS_PER_YEAR ? `${text}, ≈ ${sig(h / HOURS_PER_YEAR, 3)} years at 24 h a day` : text;
}

/**
 * The text a number input shows for `v`: `digits` significant digits. The exact value is
 * kept on the input (see setExact / readExact), so showing fewer digits loses nothing.
 */
export function inputText(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return "";
  if (v === 0) return "0";
  return String(Number(v.toPrecision(digits)));
}

/** Show `v` in a number input at its precision and remember the exact value. */
export function setExact(input, v, digits = 4) {
  input.value = inputText(v, digits);
  if (v === null || v === undefined || Number.isNaN(v)) {
    delete input.dataset.exact;
    delete input.dataset.shown;
  } else {
    input.dataset.exact = String(v);
    input.dataset.shown = input.value;
  }
}

/** The input's value: the exact one while the user has not changed the text, else the text. */
export function readExact(input) {
  if (input.value === "") return null;
  if (input.dataset.exact !== undefined && input.value === input.dataset.shown) return Number(input.dataset.exact);
  return Number(input.value);
}

const SUPERSCRIPT = { "-": "⁻", 0: "⁰", 1: "¹", 2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹" };

const KINDS = {
  tiepie_csv: "TiePie CSV",
  sinumerik_trace: "SINUMERIK trace",
  csv_trace: "CSV trace",
  mat: "MATLAB .mat",
  tdms: "NI TDMS",
  vallen_tradb: "Vallen waveforms (.tradb)",
  vallen_pridb: "Vallen hits (.pridb)",
  wav: "WAV audio",
  npy: "NumPy .npy",
};

/** An upload kind (file format) in words: "tiepie_csv" -> "TiePie CSV". */
export function kindLabel(kind) {
  if (!kind) return "–";
  return KINDS[kind] || kind.replace(/_/g, " ");
}

const JOBS = { ae_features: "AE features", compare: "comparison", calibrate: "calibration", baseline: "AE baseline" };

/** A job kind in words: "ae_features" -> "AE features". */
export function jobLabel(kind) {
  if (!kind) return "–";
  return JOBS[kind] || kind.replace(/_/g, " ");
}

/** A unit as typeset ("N*m" -> "N·m", "V^2 s" -> "V² s"); "1" (dimensionless) -> "no unit". */
export function unitLabel(unit) {
  if (unit === null || unit === undefined || unit === "") return "";
  if (unit === "1") return "no unit";
  return String(unit).replace(/\*/g, "·").replace(/\^2/g, "²").replace(/\^3/g, "³").replace(/\^-1/g, "⁻¹")
    .replace(/\b1e([+-]?\d+)\b/g, (_, e) => `10${String(Number(e)).replace(/./g, (c) => SUPERSCRIPT[c])}`);
}
