// Small DOM helpers shared by the pages: element builder, formatting, status blocks.

/** el("td", {class: "x"}, "text", childNode) */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on") && typeof v === "function") node.addEventListener(k.slice(2), v);
    else if (k === "value" && "value" in node) node.value = v;
    else node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null || c === false) continue;
    node.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return node;
}

export const demoBadge = () => el("span", { class: "badge demo", title: "generated, not measured" }, "demo data");

export function formatBytes(n) {
  const units = ["B", "KiB", "MiB", "GiB"];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) { n /= 1024; i += 1; }
  return `${n.toFixed(i ? 1 : 0)} ${units[i]}`;
}

/** A number with a sensible precision, "–" for missing values; very large or small ones
 * as "3.22 × 10⁻⁸" (what an engineer writes), never "3.22e-8". */
export function num(v, digits = 4) {
  if (v === null || v === undefined || Number.isNaN(v)) return "–";
  if (typeof v !== "number") return String(v);
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a >= 1e5 || a < 1e-3) return scientific(v, digits);
  return Number(v.toPrecision(digits)).toString();
}

const SUPERSCRIPT = { "-": "⁻", 0: "⁰", 1: "¹", 2: "²", 3: "³", 4: "⁴", 5: "⁵", 6: "⁶", 7: "⁷", 8: "⁸", 9: "⁹" };

/** "3.224 × 10⁻⁸": mantissa at `digits` significant digits (trailing zeros dropped). */
export function scientific(v, digits = 4) {
  const [m, e] = v.toExponential(digits - 1).split("e");
  const exp = String(Number(e)).replace(/./g, (c) => SUPERSCRIPT[c]);
  return `${Number(m)} × 10${exp}`;
}

export const when = (iso) => (iso ? new Date(iso).toLocaleString() : "–");

/** "No data yet" / "not available" box: the honest empty state, never made-up data. */
export function notice(text, kind = "muted") {
  return el("p", { class: `notice ${kind}`, role: kind === "error" ? "alert" : "status" }, text);
}

/** An empty state with the next step as a link: "No X yet: <a>do Y</a> to see it." */
export function todo(text, href, linkText, rest = "") {
  return el("p", { class: "notice muted", role: "status" }, text, " ", el("a", { href }, linkText), rest);
}

export function errorNotice(e, what) {
  if (e && e.notAvailable) return notice(`${what}: not available yet (${e.message}).`, "muted");
  return notice(`${what}: ${e?.message ?? e}`, "error");
}

/** A table from column specs [{label, value: row => node|text}] and rows. */
export function table(columns, rows, attrs = {}) {
  const head = el("thead", {}, el("tr", {}, columns.map((c) => el("th", { scope: "col" }, c.label))));
  const body = el("tbody", {}, rows.map((r) => el("tr", c_attrs(attrs, r), columns.map((c) => el("td", {}, c.value(r))))));
  const { rowAttrs, ...tableAttrs } = attrs;
  return el("table", tableAttrs, head, body);
}

function c_attrs(attrs, row) {
  return attrs.rowAttrs ? attrs.rowAttrs(row) : {};
}

export function section(title, id, ...children) {
  const hid = `${id}-title`;
  return el("section", { id, "aria-labelledby": hid }, el("h2", { id: hid }, title), ...children);
}

/** A labelled form control: label wraps text + control, so getByLabel finds it. */
export function field(labelText, control, hint) {
  // The wrapping label's text would include a select's current option; name it exactly.
  if (!control.hasAttribute("aria-label")) control.setAttribute("aria-label", labelText);
  return el("label", { class: "field" }, el("span", {}, labelText), control, hint ? el("small", { class: "muted" }, hint) : null);
}

/** A drop-down; its title is the chosen option's whole text (CSS may cut it with an ellipsis). */
export function select(options, value, attrs = {}) {
  const node = el("select", attrs, options.map(([v, text]) => el("option", { value: v, selected: String(v) === String(value) }, text)));
  return entitled(node);
}

/** Keep a drop-down's title the chosen option's text, also when its options are replaced. */
export function entitled(node) {
  const entitle = () => { node.title = node.selectedOptions[0]?.textContent ?? ""; };
  entitle();
  node.addEventListener("change", entitle);
  new MutationObserver(entitle).observe(node, { childList: true });
  return node;
}

export function healthBadge(cls) {
  const c = cls || "unknown";
  const text = { smooth: "smooth", normal: "normal", elevated: "elevated (3x-5x)", high_wear: "high wear", unknown: "unknown" }[c] || c;
  return el("span", { class: `badge health-${c}` }, text);
}
