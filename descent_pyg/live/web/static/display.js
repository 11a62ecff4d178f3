// descent live display: the airfield, the agents with their tracks and modes, the alerts.
// Data arrive as one self-contained snapshot per tick (server-sent events); only the newest is drawn.
// Feed text (callsigns, runway names) is only ever set with textContent, never parsed as markup.
"use strict";

(function () {
  const SVG_NS = "http://www.w3.org/2000/svg";
  const CLOSED_FADE_S = 10;
  const SYMBOL_PX = 9;
  const svg = document.getElementById("map");
  const layers = {
    airfield: document.getElementById("airfield"),
    traffic: document.getElementById("traffic"),
    alerts: document.getElementById("alert-marks"),
  };
  const state = { view: null, latest: null, drawn: null, selected: null, scheduled: false, airfield: null };
  // What the page has done, for people and for tests (read-only use).
  const stats = { ticks: 0, skipped: 0, updateMs: [], lastTick: null, lastSeq: 0, airfieldSegments: 0 };
  window.descentDisplay = stats;

  function el(name, attrs, cls) {
    const node = document.createElementNS(SVG_NS, name);
    for (const k in attrs) node.setAttribute(k, attrs[k]);
    if (cls) node.setAttribute("class", cls);
    return node;
  }

  // Amelia frame (x north, y east, metres) to the SVG's (east right, north up).
  function pt(xy) { return [xy[1], -xy[0]]; }
  function points(list) {
    let s = "";
    for (const xy of list) s += xy[1].toFixed(1) + "," + (-xy[0]).toFixed(1) + " ";
    return s;
  }
  function pxToMetres() {
    const box = svg.getBoundingClientRect();
    return state.view ? state.view[2] / Math.max(1, box.width) : 1;
  }

  function setView(v) {
    const box = svg.getBoundingClientRect();  // keep the page's aspect ratio: one scale on both axes
    const aspect = Math.max(1, box.width) / Math.max(1, box.height);
    if (v[2] / v[3] < aspect) { const w = v[3] * aspect; v = [v[0] - (w - v[2]) / 2, v[1], w, v[3]]; }
    else { const h = v[2] / aspect; v = [v[0], v[1] - (h - v[3]) / 2, v[2], h]; }
    state.view = v;
    svg.setAttribute("viewBox", v.map((n) => n.toFixed(1)).join(" "));
  }

  function drawAirfield(af) {
    state.airfield = af;
    const frag = document.createDocumentFragment();
    let count = 0;
    const kinds = [["taxiway", 12], ["hold_line", 6]];
    for (const [kind, width] of kinds) {
      for (const line of af.segments[kind] || []) {
        frag.appendChild(el("polyline", { points: points(line), "stroke-width": width }, kind));
        count += 1;
      }
    }
    for (const rw of af.runways) {
      const ends = points(rw.ends);
      frag.appendChild(el("polyline", { points: ends, "stroke-width": 2 * rw.half_width_m }, "runway"));
      frag.appendChild(el("polyline", { points: ends, "stroke-width": 2 }, "runway-centre"));
      count += 1;
      for (const lab of rw.labels) {
        const [sx, sy] = pt(lab.xy);
        const text = el("text", { x: sx, y: sy, "font-size": 70 }, "runway-name");
        text.textContent = lab.name;
        frag.appendChild(text);
      }
    }
    for (const xy of af.hold_lines) {
      const [sx, sy] = pt(xy);
      frag.appendChild(el("circle", { cx: sx, cy: sy, r: 9 }, "hold-mark"));
    }
    layers.airfield.replaceChildren(frag);
    stats.airfieldSegments = count;
    svg.dataset.airfieldSegments = String(count);
    const [[x0, y0], [x1, y1]] = af.bounds;
    const pad = 150;
    setView([y0 - pad, -x1 - pad, y1 - y0 + 2 * pad, x1 - x0 + 2 * pad]);
    document.getElementById("title").textContent = "descent live · " + af.icao;
  }

  function agentSymbol(a, scale) {
    const s = SYMBOL_PX * scale;
    const [sx, sy] = pt([a.x, a.y]);
    const g = el("g", { transform: "translate(" + sx.toFixed(1) + "," + sy.toFixed(1) + ")" }, "agent " + a.type);
    g.dataset.agentId = String(a.id);
    g.dataset.modes = String(a.modes.length);
    const body = a.type === "aircraft"
      ? el("path", { d: "M0," + (-s) + " L" + (0.7 * s) + "," + s + " L0," + (0.5 * s) + " L" + (-0.7 * s) + "," + s + " Z" })
      : a.type === "vehicle"
        ? el("rect", { x: -0.6 * s, y: -0.6 * s, width: 1.2 * s, height: 1.2 * s })
        : el("circle", { r: 0.7 * s });
    body.setAttribute("class", "body");
    body.setAttribute("transform", "rotate(" + a.heading + ")");
    body.setAttribute("stroke-width", 1.5 * scale);
    g.appendChild(body);
    const label = el("text", { x: 1.3 * s, y: -1.1 * s, "font-size": 11 * scale }, "label");
    label.textContent = a.callsign !== undefined ? a.callsign : String(a.id);
    g.appendChild(label);
    if (state.selected === a.id) g.classList.add("selected");
    return g;
  }

  function drawTraffic(snap, scale) {
    const frag = document.createDocumentFragment();
    for (const a of snap.agents) {
      if (a.track.length > 1) {
        frag.appendChild(el("polyline", { points: points(a.track), "stroke-width": 1.5 * scale }, "track"));
      }
      for (const m of a.modes) {
        const line = el("polyline", {
          points: points([[a.x, a.y]].concat(m.xy)),
          "stroke-opacity": (0.12 + 0.88 * m.p).toFixed(3),
          "stroke-width": ((0.8 + 4 * m.p) * scale).toFixed(2),
        }, "mode " + a.type);
        frag.appendChild(line);
      }
    }
    for (const a of snap.agents) frag.appendChild(agentSymbol(a, scale));
    layers.traffic.replaceChildren(frag);
  }

  function fade(alert, t) {
    return alert.state === "closed" ? Math.max(0, 1 - (t - alert.closed_t) / CLOSED_FADE_S) : 1;
  }

  function drawAlerts(snap, scale) {
    const frag = document.createDocumentFragment();
    const rows = document.createDocumentFragment();
    let open = 0;
    for (const al of snap.alerts) {
      const op = fade(al, snap.t);
      if (al.x !== null && al.y !== null) {
        const [sx, sy] = pt([al.x, al.y]);
        frag.appendChild(el("circle", { cx: sx, cy: sy, r: 18 * scale, "stroke-width": 3 * scale, opacity: op.toFixed(2) },
          "alert-mark " + al.kind));
      }
      const tr = document.createElement("tr");
      tr.className = al.state + " " + al.kind;
      tr.dataset.alertId = String(al.id);
      tr.dataset.state = al.state;
      tr.dataset.kind = al.kind;
      tr.style.opacity = op.toFixed(2);
      const cells = [al.kind === "runway_incursion" ? "incursion " + (al.runway || "") : al.kind, al.stage || "",
        al.agents.join(" / "), al.lead_s === null ? "" : String(al.lead_s), Number(al.probability).toFixed(2)];
      for (const text of cells) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      rows.appendChild(tr);
      if (al.state === "open") open += 1;
    }
    layers.alerts.replaceChildren(frag);
    document.getElementById("alert-rows").replaceChildren(rows);
    document.getElementById("no-alerts").hidden = open > 0;
  }

  function showAgent(snap) {
    const info = document.getElementById("agent-info");
    const modes = document.getElementById("agent-modes");
    const a = snap && state.selected !== null ? snap.agents.find((x) => x.id === state.selected) : null;
    if (!a) {
      if (state.selected !== null) info.dataset.agentId = "";
      return;
    }
    const rows = [["id", String(a.id)], ["callsign", a.callsign === undefined ? "—" : a.callsign], ["type", a.type],
      ["speed", a.speed_kt.toFixed(1) + " kt"], ["heading", a.heading.toFixed(0) + "°"], ["modes", String(a.modes.length)]];
    const frag = document.createDocumentFragment();
    for (const [k, v] of rows) {
      const dt = document.createElement("dt");
      dt.textContent = k;
      const dd = document.createElement("dd");
      dd.textContent = v;
      frag.append(dt, dd);
    }
    info.replaceChildren(frag);
    info.dataset.agentId = String(a.id);
    const items = document.createDocumentFragment();
    for (const m of a.modes) {
      const li = document.createElement("li");
      const end = m.xy[m.xy.length - 1];
      const dist = Math.hypot(end[0] - a.x, end[1] - a.y);
      li.textContent = "p " + m.p.toFixed(2) + " · " + dist.toFixed(0) + " m in " + m.xy.length + " s";
      items.appendChild(li);
    }
    modes.replaceChildren(items);
  }

  function render() {
    state.scheduled = false;
    const snap = state.latest;
    if (!snap || !state.airfield) return;
    const t0 = performance.now();
    const scale = pxToMetres();
    drawTraffic(snap, scale);
    drawAlerts(snap, scale);
    showAgent(snap);
    if (snap !== state.drawn) {
      if (state.drawn && snap.seq > state.drawn.seq + 1) stats.skipped += snap.seq - state.drawn.seq - 1;
      state.drawn = snap;
      stats.ticks += 1;
      stats.lastTick = snap.t;
      stats.lastSeq = snap.seq;
      const ms = performance.now() - t0;
      stats.updateMs.push(ms);
      if (stats.updateMs.length > 1000) stats.updateMs.shift();
      document.getElementById("update-ms").textContent = ms.toFixed(1);
    }
    svg.dataset.tick = String(snap.t);
    document.getElementById("clock").textContent = snap.time;
    document.getElementById("n-agents").textContent = String(snap.agents.length);
    document.getElementById("skipped").textContent = String(stats.skipped);
  }

  function schedule() {
    if (state.scheduled) return;
    state.scheduled = true;
    let done = false;
    const run = () => { if (!done) { done = true; render(); } };
    requestAnimationFrame(run);
    setTimeout(run, 100);  // background tabs throttle animation frames
  }

  function connect() {
    const conn = document.getElementById("conn");
    const source = new EventSource("/events");
    source.onopen = () => { conn.textContent = "live"; conn.className = "live"; };
    source.onerror = () => { conn.textContent = "reconnecting"; conn.className = "down"; };
    source.onmessage = (ev) => {
      state.latest = JSON.parse(ev.data);
      schedule();
    };
  }

  function installPanZoom() {
    let drag = null;
    svg.addEventListener("pointerdown", (ev) => {
      drag = { x: ev.clientX, y: ev.clientY, view: state.view.slice(), moved: false };
      svg.setPointerCapture(ev.pointerId);
    });
    svg.addEventListener("pointermove", (ev) => {
      if (!drag) return;
      const k = pxToMetres();
      const dx = ev.clientX - drag.x;
      const dy = ev.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 3) { drag.moved = true; svg.classList.add("dragging"); }
      setView([drag.view[0] - dx * k, drag.view[1] - dy * k, drag.view[2], drag.view[3]]);
    });
    svg.addEventListener("pointerup", (ev) => {
      const wasClick = drag && !drag.moved;
      drag = null;
      svg.classList.remove("dragging");
      if (wasClick) pick(ev);
    });
    svg.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      const box = svg.getBoundingClientRect();
      const f = Math.exp(Math.sign(ev.deltaY) * 0.15);
      const [vx, vy, vw, vh] = state.view;
      const mx = vx + (ev.clientX - box.left) / box.width * vw;
      const my = vy + (ev.clientY - box.top) / box.height * vh;
      setView([mx - (mx - vx) * f, my - (my - vy) * f, vw * f, vh * f]);
      schedule();
    }, { passive: false });
  }

  function pick(ev) {
    const target = document.elementFromPoint(ev.clientX, ev.clientY);
    const g = target && target.closest ? target.closest("g.agent") : null;
    state.selected = g ? Number(g.dataset.agentId) : null;
    if (!g) {
      document.getElementById("agent-info").replaceChildren();
      document.getElementById("agent-modes").replaceChildren();
    }
    schedule();
  }

  fetch("/airfield.json").then((r) => r.json()).then((af) => {
    drawAirfield(af);
    installPanZoom();
    connect();
    schedule();
  });
})();
