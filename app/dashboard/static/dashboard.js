// tipforce dashboard charts (plotly, bundled with the package).
"use strict";
const tipforce = (() => {
  const SURFACE_COLOURS = { wood: "#a0522d", steel: "#4a6fa5", composite: "#2f9e6e" };
  const TOOL_SYMBOLS = { standard: "circle", hard: "square", soft: "diamond" };
  const FALLBACK = ["#8e44ad", "#d35400", "#16a085", "#7f8c8d"];
  const SYMBOL_FALLBACK = ["x", "triangle-up", "cross", "star", "hexagon", "pentagon"];
  const layoutBase = { margin: { l: 56, r: 16, t: 16, b: 48 }, font: { size: 13 },
                       paper_bgcolor: "#fff", plot_bgcolor: "#fff" };
  const config = { responsive: true, displaylogo: false };

  // Colour by a context's first label value (the swab's surface), symbol by its last (tool).
  function colour(group, i) { return SURFACE_COLOURS[group] || FALLBACK[i % FALLBACK.length]; }
  function symbol(marker, i) {
    return TOOL_SYMBOLS[marker] || SYMBOL_FALLBACK[i % SYMBOL_FALLBACK.length];
  }

  function pcaMap(id) {
    const el = document.getElementById(id);
    if (!el) return;
    const points = JSON.parse(el.dataset.points || "[]");
    if (!points.length) { el.textContent = "No context vectors yet."; el.style.height = "auto"; return; }
    const groups = new Map();
    points.forEach((p) => {
      const key = p.name;
      if (!groups.has(key)) groups.set(key, []);
      groups.get(key).push(p);
    });
    const traces = [...groups.entries()].map(([key, ps], i) => ({
      name: key, type: "scatter", mode: "markers+text",
      x: ps.map((p) => p.x), y: ps.map((p) => p.y),
      text: ps.map((p) => (p.current ? key : "")), textposition: "top center",
      textfont: { size: 11, color: "#555" },
      customdata: ps.map((p) => [p.revision, p.context_id]),
      hovertemplate: `${key} r%{customdata[0]}<br>PC1 %{x:.3f}, PC2 %{y:.3f}<extra></extra>`,
      marker: { color: colour(ps[0].group, i), symbol: symbol(ps[0].marker, i),
                size: ps.map((p) => (p.current ? 15 : 8)), opacity: ps.map((p) => (p.current ? 1 : 0.45)),
                line: { width: 1, color: "#fff" } },
    }));
    Plotly.newPlot(el, traces, { ...layoutBase, xaxis: { title: { text: "PC1" }, zeroline: false },
      yaxis: { title: { text: "PC2" }, zeroline: false }, legend: { orientation: "v" } }, config);
    el.on("plotly_click", (ev) => {
      const cid = ev.points[0].customdata[1];
      window.location.href = `${window.location.pathname.replace(/\/$/, "")}/contexts/${cid}`;
    });
  }

  function zChart(id) {
    const el = document.getElementById(id);
    if (!el) return;
    const revs = JSON.parse(el.dataset.z).revisions;
    const traces = revs.map((r) => ({
      type: "bar", name: `r${r.revision}${r.current ? " (current)" : ""}`,
      x: r.z.map((_, i) => `z${i + 1}`), y: r.z, opacity: r.current ? 1 : 0.5,
    }));
    Plotly.newPlot(el, traces, { ...layoutBase, barmode: "group", yaxis: { title: { text: "value" } } }, config);
  }

  function livePanel(id, listUrl) {
    const el = document.getElementById(id);
    const pick = document.getElementById("stream-pick");
    const info = document.getElementById("stream-info");
    const tbody = document.querySelector("#stream-table tbody");
    const engines = document.getElementById("engines");
    const windowS = 10;
    let current = "", next = 0, busy = false;
    Plotly.newPlot(el, [
      { name: "estimate (N)", x: [], y: [], mode: "lines", line: { color: "#2f6fdf", width: 2 } },
      { name: "FSR (N)", x: [], y: [], mode: "lines", line: { color: "#c53030", width: 1.5 } },
    ], { ...layoutBase, xaxis: { title: { text: "time since open (s)" } },
         yaxis: { title: { text: "tip force (N)" } }, legend: { orientation: "h", y: 1.08 } }, config);

    async function refreshList() {
      const r = await fetch(listUrl);
      if (!r.ok) return;
      const body = await r.json();
      const ids = body.streams.map((s) => s.id);
      const have = new Set([...pick.options].map((o) => o.value));
      body.streams.forEach((s) => {
        if (!have.has(s.id)) {
          const o = document.createElement("option");
          o.value = s.id; o.textContent = `${s.label || s.id} · ${s.model} · ${s.context}`;
          pick.appendChild(o);
        }
      });
      [...pick.options].forEach((o) => { if (o.value && !ids.includes(o.value)) o.remove(); });
      tbody.innerHTML = body.streams.map((s) => `<tr><td><code>${s.id}</code></td><td>${s.label}</td>` +
        `<td>${s.model}</td><td>${s.context}</td><td>${s.mode}</td><td>${s.samples}</td>` +
        `<td>${s.errors}</td><td>${s.idle_s}</td></tr>`).join("") ||
        "<tr><td colspan=8>no live streams</td></tr>";
      engines.textContent = body.engines.map((e) => `${e.model} (${e.strategy}): ${e.slots_in_use} ` +
        `streams, ${e.ticks} ticks, ${e.calls} ORT calls, largest batch ${e.max_batch}`).join(" · ");
      if (!current && ids.length) { pick.value = ids[0]; select(ids[0]); }
    }

    function select(idv) {
      current = idv; next = 0;
      Plotly.restyle(el, { x: [[], []], y: [[], []] });
    }

    async function poll() {
      if (!current || busy) return;
      busy = true;
      try {
        const r = await fetch(`${listUrl}/${current}?after=${next}`);
        if (!r.ok) { info.textContent = "stream closed"; current = ""; return; }
        const b = await r.json();
        info.textContent = `${b.samples} samples, ${b.frames} frames, context ${b.context}`;
        if (b.t.length) {
          const keep = windowS * 300;
          Plotly.extendTraces(el, { x: [b.t, b.t], y: [b.estimate_n, b.fsr_n] }, [0, 1], keep);
          next = b.next;
        }
      } finally { busy = false; }
    }

    pick.addEventListener("change", () => select(pick.value));
    refreshList(); setInterval(refreshList, 2000); setInterval(poll, 200);
  }

  return { pcaMap, zChart, livePanel };
})();
