// The head of a CSV trace, read in the browser before it is sent: delimiter, header row,
// columns and what they measure, axes in the file, time column. Pure functions (no DOM);
// the server parses the whole file again and has the last word.

/** How much of a file is read to map its columns (bytes). */
export const HEAD_BYTES = 65536;

/** Signal kinds the upload form can map, in the order the mapping panel lists them. */
export const KINDS = [
  ["position_setpoint", "Position setpoint"],
  ["position_actual", "Position actual"],
  ["current", "Current"],
  ["following_error", "Following error"],
  ["velocity_setpoint", "Velocity setpoint"],
  ["velocity_actual", "Velocity actual"],
  ["torque", "Torque"],
];

const DELIMITERS = ["\t", ";", "|", ","]; // the server's order: a comma may be a decimal comma
const MISSING = new Set(["", "nan", "NaN", "NAN", "null", "NULL", "NA", "n/a"]);
// The server's default time column names (csv_trace.TIME_NAMES), unit stripped, lower case.
const TIME_NAMES = new Set(["time", "t", "zeit", "timestamp", "time_s", "sec", "seconds", "relative time"]);
// Units the server reads from a header like "x [mm]" (csv_trace.UNITS keys).
const UNITS = new Set(["s", "ms", "us", "µs", "min", "m", "mm", "um", "µm", "nm", "in", "rad", "deg", "°", "rev",
  "m/s", "mm/s", "m/min", "mm/min", "rad/s", "deg/s", "deg/min", "rpm", "1/min", "rev/min", "m/s^2", "m/s2",
  "mm/s^2", "mm/s2", "A", "mA", "V", "mV", "W", "kW", "N", "kN", "Nm", "N*m", "N·m", "N.m", "%", "-", "1"]);
const HEADER_UNIT = /^(.*?)\s*[[(]([^[\]()]*)[\])]\s*$/;

// Signal names of other controls' exports (`X1_CommandPosition`), compared without case,
// "_", "-", "." and blanks; the first name of a kind wins over the later ones.
const SIGNAL_NAMES = {
  position_setpoint: ["commandposition", "cmdposition", "positioncommand", "setposition", "positionsetpoint", "cmdpos", "poscmd"],
  position_actual: ["actualposition", "actposition", "positionactual", "actpos", "posact"],
  current: ["currentfeedback", "actualcurrent", "current", "outputcurrent", "currentactual"],
  following_error: ["followingerror", "followerror", "positionerror", "lagerror", "lag", "controldeviation"],
  velocity_setpoint: ["commandvelocity", "cmdvelocity", "velocitycommand", "velocitysetpoint", "setvelocity"],
  velocity_actual: ["actualvelocity", "actvelocity", "velocityactual", "actualspeed"],
  torque: ["torque", "actualtorque", "commandtorque", "torquecommand", "torquesetpoint"],
};
// SINUMERIK NC variables (path, 32/64 suffix and axis index stripped) the form can map; the
// server knows these and their units itself (sinumerik.VARIABLES). Motor speed (rpm) is not
// a load-side velocity, so it is left to the server.
const NC_NAMES = {
  nckServoDataCmdPos1stEnc: "position_setpoint", nckServoDataCmdPos2ndEnc: "position_setpoint", cmdContrPos: "position_setpoint",
  nckServoDataActPos1stEnc: "position_actual", nckServoDataActPos2ndEnc: "position_actual", measPos1: "position_actual", measPos2: "position_actual",
  nckServoDataCtrlDev: "following_error", lag: "following_error", vaLagError: "following_error",
  nckServoDataCmdVelCtrlIn: "velocity_setpoint", aaVactB: "velocity_actual", aaVactM: "velocity_actual",
  nckServoDataActCurr: "current", aaCurr: "current", vaCurr: "current",
  nckServoDataCmdTorque: "torque", aaTorque: "torque", vaTorque: "torque",
};
const NC_NAME = /^\+?\/(?:Nck|Channel|DriveVsa|Plc)\/(?:.*\/)?!?(?:SD\/|SEMA\/)?([A-Za-z][A-Za-z0-9]*?)(?:32|64)?\s*\[\s*u\d+\s*[;,]\s*(\d+)\s*\]\s*$/;
const PREFIXED = /^([A-Za-z]{1,2}\d{0,2})[_.\- ](.+)$/;
const AE_HINTS = /multi channel export|sample frequency|record length|pre samples/i;

/**
 * The head's bytes as text: UTF-8 (a BOM dropped), else Latin-1 as the server reads it.
 * A head cut from a longer file ends at its last complete line.
 */
export function decodeHead(bytes, truncated = false) {
  let end = bytes.length;
  if (truncated) {
    end = bytes.lastIndexOf(10);
    if (end < 0) return "";
  }
  const head = bytes.subarray(0, end);
  try {
    return new TextDecoder("utf-8", { fatal: true }).decode(head);
  } catch {
    return new TextDecoder("latin1").decode(head);
  }
}

/** Split one line; double quotes protect delimiters ("a;b"). */
export function splitLine(line, delim) {
  if (!line.includes('"')) return line.split(delim).map((f) => f.trim());
  const out = [];
  let cur = "";
  let quoted = false;
  for (let i = 0; i < line.length; i += 1) {
    const c = line[i];
    if (c === '"') {
      if (quoted && line[i + 1] === '"') { cur += '"'; i += 1; } else quoted = !quoted;
    } else if (c === delim && !quoted) { out.push(cur.trim()); cur = ""; } else cur += c;
  }
  out.push(cur.trim());
  return out;
}

/** A number as the server reads it (decimal comma allowed); empty / NaN cells count too. */
export function isNumber(text) {
  if (MISSING.has(text)) return true;
  const t = text.includes(",") && !text.includes(".") ? text.replace(",", ".") : text;
  return t.trim() !== "" && Number.isFinite(Number(t));
}

/** The delimiter giving the same field count (> 1) on every sample line, else the most used one. */
export function detectDelimiter(lines) {
  for (const d of DELIMITERS) {
    const counts = new Set(lines.map((l) => splitLine(l, d).length));
    if (counts.size === 1 && [...counts][0] > 1) return d;
  }
  const least = (d) => Math.min(...lines.map((l) => l.split(d).length - 1));
  const best = DELIMITERS.reduce((a, b) => (least(b) > least(a) ? b : a));
  return least(best) > 0 ? best : null;
}

/**
 * Index of the first data row and of the header row above it (null: no header).
 * Data: the first all-numeric row of two or more fields; when text columns run through the
 * data (a "Machining_Process" column), the first row of the data's width whose numeric
 * columns (those numeric in the last rows) hold numbers.
 */
export function findData(rows) {
  const header = (i) => (i > 0 && rows[i - 1].length >= 2 ? i - 1 : null);
  const filled = (r) => r.length > 1 && r.some((x) => !MISSING.has(x));
  for (let i = 0; i < rows.length; i += 1) {
    if (filled(rows[i]) && rows[i].every(isNumber)) return { header: header(i), data: i };
  }
  const tail = rows.slice(-20);
  const width = tail.length ? tail[tail.length - 1].length : 0;
  const numeric = [...Array(width).keys()].filter((j) => tail.every((r) => r.length === width && isNumber(r[j]) && r[j] !== ""));
  if (width < 2 || !numeric.length) return null;
  for (let i = 0; i < rows.length; i += 1) {
    if (rows[i].length === width && numeric.every((j) => isNumber(rows[i][j]) && rows[i][j] !== "")) return { header: header(i), data: i };
  }
  return null;
}

/** "x [mm]" -> {name: "x", unit: "mm"} the way the server names the column; else {name, unit: ""}. */
export function headerUnit(raw) {
  const m = HEADER_UNIT.exec(raw);
  if (m && UNITS.has(m[2].trim()) && !NC_NAME.test(raw)) return { name: m[1] || raw, unit: m[2].trim() };
  return { name: raw, unit: "" };
}

/** What one column measures and of which axis in the file: {kind, fileAxis} or null. */
export function recognise(name) {
  const nc = NC_NAME.exec(name);
  if (nc) return NC_NAMES[nc[1]] ? { kind: NC_NAMES[nc[1]], fileAxis: nc[2], rank: 0 } : null;
  const m = PREFIXED.exec(name);
  const key = (m ? m[2] : name).toLowerCase().replace(/[\s_.\-]/g, "");
  for (const [kind, names] of Object.entries(SIGNAL_NAMES)) {
    const rank = names.indexOf(key);
    if (rank >= 0) return { kind, fileAxis: m ? m[1] : null, rank };
  }
  return null;
}

export const isTimeName = (name) => TIME_NAMES.has(headerUnit(name).name.trim().toLowerCase());

/**
 * Read the head of a CSV file.
 *
 * @param {string} text  the first bytes of the file as text, ending at a line end (decodeHead)
 * @returns {{delimiter, columns: {name, unit}[], metadata: string[][], firstData, timeColumn,
 *   fileAxes: string[], guess: Object<string, Object<string, string>>, content: "trace"|"ae"} | null}
 *   null when this is not a delimited table with numeric rows. `guess[fileAxis][kind]` is a
 *   column name ("" for columns without an axis prefix).
 */
export function readHead(text) {
  if (!text || text.includes("\u0000") || /^\s*</.test(text)) return null;
  const lines = text.replace(/^\uFEFF/, "").split(/\r\n|\r|\n/).filter((l) => l.trim());
  if (lines.length < 2) return null;
  const delimiter = detectDelimiter(lines.slice(-50));
  if (!delimiter) return null;
  const rows = lines.map((l) => splitLine(l, delimiter));
  const found = findData(rows);
  if (!found) return null;
  const width = Math.max(rows[found.data].length, found.header === null ? 0 : rows[found.header].length);
  const names = found.header === null ? [] : rows[found.header];
  const columns = [...Array(width).keys()].map((i) => (names[i] ? headerUnit(names[i]) : { name: `col${i + 1}`, unit: "" }));
  const metadata = rows.slice(0, found.header ?? found.data);
  const timeColumn = columns.find((c) => isTimeName(c.name))?.name ?? null;
  const { fileAxes, guess } = guessKinds(columns.map((c) => c.name));
  const aeHint = metadata.some((r) => AE_HINTS.test(r.join(" "))) || columns.some((c) => /^ch(annel)?\s*\d+$/i.test(c.name));
  const content = aeHint && !fileAxes.length && !Object.keys(guess[""] || {}).length ? "ae" : "trace";
  return { delimiter, columns, metadata, firstData: rows[found.data], timeColumn, fileAxes, guess, content };
}

/** The best column of each kind, per axis in the file (first-listed name wins). */
export function guessKinds(names) {
  const best = {};
  const fileAxes = [];
  for (const name of names) {
    const r = recognise(name);
    if (!r) continue;
    const ax = r.fileAxis ?? "";
    if (ax && !fileAxes.includes(ax)) fileAxes.push(ax);
    best[ax] = best[ax] || {};
    const held = best[ax][r.kind];
    if (!held || r.rank < held.rank) best[ax][r.kind] = { name, rank: r.rank };
  }
  const guess = Object.fromEntries(Object.entries(best).map(([ax, kinds]) => [ax, Object.fromEntries(Object.entries(kinds).map(([k, v]) => [k, v.name]))]));
  return { fileAxes, guess };
}

/**
 * The machine axis each file axis most likely is: the same name, else the one machine axis
 * with its letter (X1 -> X). Axis numbers (SINUMERIK "7") are not guessed.
 */
export function guessAxisMap(fileAxes, machineAxes) {
  const out = {};
  for (const fa of fileAxes) {
    const same = machineAxes.find((a) => a.toLowerCase() === fa.toLowerCase());
    const letter = fa.replace(/\d+$/, "").toLowerCase();
    const byLetter = letter ? machineAxes.filter((a) => a.replace(/\d+$/, "").toLowerCase() === letter) : [];
    out[fa] = same || (byLetter.length === 1 ? byLetter[0] : "");
  }
  return out;
}

/**
 * The form field `columns`: "kind=column[:unit], ..." or, for several file axes,
 * "kind@axis=column[:unit]". `mapping` is [{kind, fileAxis, column, unit}]; rows without a
 * column are left out.
 */
export function columnsField(mapping, withAxis) {
  return mapping
    .filter((m) => m.column)
    .map((m) => `${m.kind}${withAxis && m.fileAxis ? `@${m.fileAxis}` : ""}=${m.column}${m.unit ? `:${m.unit}` : ""}`)
    .join(", ");
}

/** The form field `axis_map`: "X1=X, Y1=Y1" from {fileAxis: machineAxis} (unmapped left out). */
export function axisMapField(map) {
  return Object.entries(map).filter(([, v]) => v).map(([k, v]) => `${k}=${v}`).join(", ");
}

/** Parse a `columns` field back into [{kind, fileAxis, column, unit}] (fileAxis "" without @). */
export function parseColumns(text) {
  const out = [];
  for (const part of (text || "").split(",")) {
    const at = part.indexOf("=");
    if (at < 0) continue;
    const [kind, fileAxis = ""] = part.slice(0, at).trim().split("@");
    const spec = part.slice(at + 1).trim();
    const colon = spec.lastIndexOf(":");
    const [column, unit] = colon > 0 ? [spec.slice(0, colon), spec.slice(colon + 1)] : [spec, ""];
    out.push({ kind: kind.trim(), fileAxis: fileAxis.trim(), column: column.trim(), unit: unit.trim() });
  }
  return out;
}

/** Parse "a=b, c=d" back into {a: "b", c: "d"} (an upload's stored axis_map). */
export function parsePairs(text) {
  const out = {};
  for (const part of (text || "").split(",")) {
    const [k, ...rest] = part.split("=");
    if (k.trim() && rest.length) out[k.trim()] = rest.join("=").trim();
  }
  return out;
}
