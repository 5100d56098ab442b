// Machines and axes as data: every machine with its axes (drive template, travel, reference,
// parameters with where each value came from); engineers also create machines, add, edit
// and remove axes, edit parameters and attach a SINUMERIK machine-data file.
import { api } from "../api.js";
import { demoBadge, el, errorNotice, field, notice, num, section, select } from "../dom.js";
import { readExact, setExact, unitLabel } from "../format.js";

const unitOf = (kind) => (kind === "rotary" ? "deg" : "mm");
const canEdit = () => ["engineer", "admin"].includes(document.body.dataset.role);

export async function render(root) {
  const msg = el("div", { id: "machines-message", "aria-live": "polite" });
  const list = el("div", { id: "machines-list" }, el("p", { class: "muted" }, "Loading…"));
  root.append(section("Machines and axes", "machines-data", msg, list));
  const [machines, templateList] = await Promise.all([api.machines(), api.driveTemplates()]);
  const templates = Object.fromEntries(templateList.map((t) => [t.name, t]));
  const edit = canEdit();
  const say = (node) => msg.replaceChildren(node || "");
  const fail = (what, form) => (e) => {
    say(errorNotice(e, what));
    markField(form, e.field);
  };

  const draw = (items) => {
    list.replaceChildren();
    if (!items.length) { list.append(notice(canEdit() ? "No machines yet: create one below with its axes (name, drive template, travel)." : "No machines yet: an engineer creates them here (log in as one).")); return; }
    for (const m of items) list.append(machineBlock(m));
  };
  const reload = async (note) => {
    draw(await api.machines());
    say(note ? notice(note, "muted") : null);
  };

  function machineBlock(m) {
    const title = el("h3", {}, `${m.name} `);
    if (m.is_demo) title.append(demoBadge());
    const editor = el("div", { class: "axis-editor" });
    const head = ["Axis", "Kind", "Template", "Travel", "Travel from", "Reference", "Parameters (SI) and their source"];
    if (edit) head.push("");
    const rows = m.axes.map((a) => el("tr", { "data-axis": a.name },
      el("th", { scope: "row" }, a.name, a.role ? el("div", { class: "muted small" }, a.role) : null,
        a.master_axis ? el("div", { class: "muted small" }, `follows ${a.master_axis}`) : null),
      el("td", {}, a.kind),
      el("td", {}, a.drive ? el("span", { title: templates[a.drive]?.title || "" }, a.drive) : "–",
        a.preset ? el("div", { class: "muted small" }, `preset ${a.preset}`) : null,
        a.description ? el("div", { class: "muted small" }, a.description) : null),
      el("td", {}, a.travel_min === null ? "unknown" : `${num(a.travel_min, 6)} … ${num(a.travel_max, 6)} ${a.travel_unit}`),
      el("td", {}, a.travel_source),
      el("td", {}, a.has_reference ? "yes" : "no"),
      el("td", {}, parameterList(a)),
      edit ? el("td", { class: "actions" },
        el("button", { type: "button", class: "small", "aria-label": `Edit axis ${a.name} of ${m.name}`, onclick: () => editor.replaceChildren(axisEditor(m, a)) }, "Edit"), " ",
        m.is_demo ? null : el("button", { type: "button", class: "small", "aria-label": `Remove axis ${a.name} of ${m.name}`, onclick: () => removeAxis(m, a) }, "Remove")) : null));
    const table = el("table", { class: "axes-data", "data-machine": m.name },
      el("thead", {}, el("tr", {}, head.map((h) => el("th", { scope: "col" }, h)))), el("tbody", {}, rows));
    return el("div", { class: "machine", "data-machine": m.name }, title,
      el("p", { class: "muted" }, [m.control, m.description].filter(Boolean).join(" — ")),
      el("div", { class: "scroll" }, table), editor, edit ? addAxisForm(m) : null);
  }

  function parameterList(a) {
    const names = Object.keys(a.parameters).sort();
    if (!names.length) return el("span", { class: "muted" }, a.preset ? `the preset's values` : a.drive ? "template defaults" : "–");
    const units = Object.fromEntries((templates[a.drive]?.parameters || []).map((p) => [p.name, p.unit]));
    return el("ul", { class: "plain small" }, names.map((n) => el("li", { "data-param": n },
      `${n} = ${num(a.parameters[n])} ${unitLabel(units[n] ?? "")} `, el("span", { class: "muted" }, `(${a.parameter_sources[n] ?? "?"})`))));
  }

  async function removeAxis(m, a) {
    if (!window.confirm(`Remove axis ${a.name} of ${m.name}? Its parameter sets, baselines and alarms go with it.`)) return;
    try {
      await api.removeAxis(m.name, a.name);
      await reload(`Axis ${a.name} of ${m.name} removed.`);
    } catch (e) { say(errorNotice(e, `Remove ${a.name}`)); }
  }

  function addAxisForm(m) {
    const row = axisRow(`New axis of ${m.name}`, "");
    const form = el("form", { class: "inline-form add-axis", "aria-label": `Add an axis to ${m.name}` }, ...row.nodes,
      el("button", { type: "submit" }, "Add axis"));
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      try {
        await api.addAxis(m.name, row.value());
        await reload(`Axis added to ${m.name}.`);
      } catch (e) { fail(`Add an axis to ${m.name}`, form)(e); }
    });
    return form;
  }

  /** The inputs of one axis (name, template, kind, travel, role, master); data-field names
   * the API field so an error can point at its input. */
  function axisRow(label, prefix) {
    const f = (name) => (prefix ? `${prefix}.${name}` : name);
    const name = el("input", { type: "text", size: 8, required: true, "data-field": f("name") });
    const options = [["", "(none)"], ...templateList.map((t) => [t.name, `${t.name} (${t.kind})`])];
    const drive = select(options, "", { "data-field": f("drive") });
    const kind = select([["linear", "linear"], ["rotary", "rotary"]], "linear", { "data-field": f("kind") });
    const lo = el("input", { type: "number", step: "any", "data-field": f("travel_min") });
    const hi = el("input", { type: "number", step: "any", "data-field": f("travel_max") });
    const role = el("input", { type: "text", size: 12, "data-field": f("role") });
    const master = el("input", { type: "text", size: 6, "data-field": f("master_axis") });
    const unitText = el("span", { class: "muted" }, "mm");
    const follow = () => {
      const t = templates[drive.value];
      if (t) kind.value = t.kind;
      kind.disabled = Boolean(t); // the template decides the kind
      unitText.textContent = unitOf(kind.value);
    };
    drive.addEventListener("change", follow);
    kind.addEventListener("change", follow);
    const nodes = [
      field(`${label} name`, name), field(`${label} template`, drive), field(`${label} kind`, kind),
      field(`${label} travel min`, lo), field(`${label} travel max`, hi), unitText,
      field(`${label} role`, role), field(`${label} master axis`, master, "gantry slave: its master"),
    ];
    const value = () => {
      const out = { name: name.value.trim(), kind: kind.value };
      if (drive.value) out.drive = drive.value;
      if (lo.value !== "") out.travel_min = Number(lo.value);
      if (hi.value !== "") out.travel_max = Number(hi.value);
      if (role.value.trim()) out.role = role.value.trim();
      if (master.value.trim()) out.master_axis = master.value.trim();
      return out;
    };
    return { nodes, value };
  }

  function axisEditor(m, a) {
    const t = templates[a.drive];
    const role = el("input", { type: "text", value: a.role, "data-field": "role" });
    const description = el("input", { type: "text", size: 40, value: a.description, "data-field": "description" });
    const sameKind = templateList.filter((x) => x.kind === a.kind).map((x) => [x.name, x.name]);
    const drive = select([["", "(none)"], ...sameKind], a.drive ?? "", { "data-field": "drive" });
    const lo = el("input", { type: "number", step: "any", value: a.travel_min ?? "", "data-field": "travel_min" });
    const hi = el("input", { type: "number", step: "any", value: a.travel_max ?? "", "data-field": "travel_max" });
    const inputs = {};
    const known = t ? t.parameters : [];
    const extra = Object.keys(a.parameters).filter((n) => !known.some((p) => p.name === n)).sort();
    const paramRow = (n, unit, meaning, dflt) => {
      const input = el("input", { type: "number", step: "any", "aria-label": `${n} (${unit || "SI"})`, "data-field": `parameters.${n}` });
      setExact(input, a.parameters[n]); // 4 significant digits shown, the exact value kept
      inputs[n] = input;
      return el("tr", { "data-param": n }, el("th", { scope: "row" }, n), el("td", {}, input), el("td", {}, unitLabel(unit)),
        el("td", {}, dflt === null ? "–" : num(dflt, 6)), el("td", { class: "muted" }, a.parameter_sources[n] ?? (a.preset ? "preset" : "template default")),
        el("td", { class: "muted small" }, meaning));
    };
    const params = el("table", { class: "metrics axis-params" },
      el("thead", {}, el("tr", {}, ["name", "value", "unit", "default", "source", "meaning"].map((h) => el("th", { scope: "col" }, h)))),
      el("tbody", {}, known.map((p) => paramRow(p.name, p.unit, `${p.meaning} [${p.source}]`, p.default)),
        extra.map((n) => paramRow(n, "", "not a template parameter (e.g. from machine data)", null))));
    const form = el("form", { class: "axis-edit", "aria-label": `Edit axis ${a.name} of ${m.name}` });
    const patch = () => {
      const out = {};
      if (role.value !== a.role) out.role = role.value;
      if (description.value !== a.description) out.description = description.value;
      if ((drive.value || null) !== a.drive) out.drive = drive.value || null;
      const newLo = lo.value === "" ? null : Number(lo.value);
      const newHi = hi.value === "" ? null : Number(hi.value);
      if (newLo !== a.travel_min || newHi !== a.travel_max) { out.travel_min = newLo; out.travel_max = newHi; }
      const changed = {};
      for (const [n, input] of Object.entries(inputs)) {
        const stored = a.parameters[n];
        if (input.value === "") { if (stored !== undefined) changed[n] = null; }
        else if (readExact(input) !== stored) changed[n] = readExact(input);
      }
      if (Object.keys(changed).length) out.parameters = changed;
      return out;
    };
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = patch();
      if (!Object.keys(body).length) { say(notice("Nothing changed.", "muted")); return; }
      try {
        await api.editAxis(m.name, a.name, body);
        await reload(`Axis ${a.name} of ${m.name} saved.`);
      } catch (e) { fail(`Save ${a.name}`, form)(e); }
    });
    const file = el("input", { type: "file", "aria-label": `Machine-data file for ${a.name}` });
    const mdAxis = el("input", { type: "text", size: 6, placeholder: "AX1", "aria-label": "Axis in the file (md_axis)" });
    const attach = el("button", { type: "button", onclick: async () => {
      if (!file.files.length) { say(notice("Choose a machine-data file first.", "error")); return; }
      try {
        const r = await api.attachMachineData(m.name, a.name, file.files[0], mdAxis.value.trim() || undefined);
        const kept = r.kept.length ? ` Kept the values typed by a user: ${r.kept.join(", ")}.` : "";
        await reload(`Machine data of ${r.md_axis ?? file.files[0].name} applied to ${a.name}: ${Object.keys(r.applied).join(", ") || "nothing"}.${kept} Travel ${r.travel}.`);
      } catch (e) { say(errorNotice(e, `Machine data for ${a.name}`)); }
    } }, "Attach machine data");
    form.append(
      el("h4", {}, `Edit ${m.name} ${a.name}`, t ? el("span", { class: "muted" }, ` — ${t.title}`) : null),
      el("div", { class: "inline-form" }, field("Role", role), field("Description", description), field("Template", drive),
        field(`Travel min (${unitOf(a.kind)})`, lo), field(`Travel max (${unitOf(a.kind)})`, hi)),
      known.length || extra.length ? el("div", { class: "scroll" }, params) : notice("Choose a template to set parameters."),
      el("div", { class: "inline-form" }, el("button", { type: "submit" }, "Save axis"),
        el("button", { type: "button", class: "small", onclick: () => form.remove() }, "Close")),
      el("div", { class: "inline-form" }, field("SINUMERIK machine data", file, "values typed by a user are kept"), field("md_axis", mdAxis), attach));
    return form;
  }

  draw(machines);
  if (edit) root.append(section("New machine", "new-machine", createForm()));

  function createForm() {
    const name = el("input", { type: "text", required: true, "data-field": "name" });
    const control = el("input", { type: "text", size: 24, placeholder: "SINUMERIK 840D sl", "data-field": "control" });
    const description = el("input", { type: "text", size: 40, "data-field": "description" });
    const axes = el("div", { class: "axis-rows" });
    const rows = [];
    const addRow = () => {
      const i = rows.length;
      const row = axisRow(`Axis ${i + 1}`, `axes[${i}]`);
      rows.push(row);
      axes.append(el("div", { class: "inline-form axis-row", "data-row": i }, ...row.nodes));
    };
    addRow();
    const form = el("form", { id: "new-machine-form", "aria-label": "New machine" },
      el("div", { class: "inline-form" }, field("Machine name", name), field("Control", control), field("Description", description)),
      axes,
      el("div", { class: "inline-form" }, el("button", { type: "button", class: "small", onclick: addRow }, "Add axis row"),
        el("button", { type: "submit" }, "Create machine")));
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const values = rows.map((r) => r.value());
      while (values.length && !values[values.length - 1].name) values.pop(); // unused rows at the end
      const body = { name: name.value.trim(), control: control.value.trim(), description: description.value.trim(), axes: values };
      try {
        const created = await api.createMachine(body);
        form.replaceWith(createForm());
        await reload(`Machine ${created.name} created with ${created.axes.length} axes.`);
      } catch (e) { fail("Create machine", form)(e); }
    });
    return form;
  }
}

/** Mark the input whose data-field is the API error's field. */
function markField(form, name) {
  for (const x of form.querySelectorAll("[aria-invalid]")) x.removeAttribute("aria-invalid");
  if (!name) return;
  const input = form.querySelector(`[data-field="${CSS.escape(name)}"]`) || form.querySelector(`[data-field="${CSS.escape(name.replace(/\.[^.]*$/, ""))}"]`);
  if (input) { input.setAttribute("aria-invalid", "true"); input.focus(); }
}
