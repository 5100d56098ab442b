// Chart builders: pure functions from API JSON to Plotly {data, layout} specs.

/** Uploads over time, one row per machine/axis, marker area ~ file size. */
export function uploadsTimeline(uploads) {
  const groups = new Map();
  for (const u of uploads) {
    const key = u.kind;
    if (!groups.has(key)) groups.set(key, []);
    groups.get(key).push(u);
  }
  const data = [...groups.entries()].map(([kind, items]) => ({
    type: "scatter",
    mode: "markers",
    name: kind,
    x: items.map((u) => u.recorded_at || u.received_at),
    y: items.map((u) => `${u.machine} ${u.axis ?? "–"}`),
    text: items.map((u) => `${u.original_filename}${u.is_demo ? " (demo data)" : ""}`),
    hovertemplate: "%{text}<br>%{x}<extra>%{fullData.name}</extra>",
    marker: {
      size: items.map((u) => 8 + 4 * Math.log10(1 + u.size_bytes / 1e4)),
      symbol: items.map((u) => (u.is_demo ? "diamond-open" : "circle")),
    },
  }));
  const layout = {
    margin: { l: 90, r: 20, t: 10, b: 40 },
    xaxis: { type: "date", title: { text: "recorded (or received) at" } },
    yaxis: { type: "category", automargin: true },
    legend: { orientation: "h", y: -0.25 },
    annotations: data.length ? [] : [{ text: "no uploads yet", showarrow: false,
      xref: "paper", yref: "paper", x: 0.5, y: 0.5 }],
  };
  return { data, layout };
}
