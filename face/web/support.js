// shieldpose face: one support (/support/<pc>/<id>). Current values live from /api/events,
// history plots (SVG drawn here) from /api/supports/<pc>/<id>/history?minutes=N.
//
// DOM contract: #height-mm (1 decimal) and #pitch-deg (2 decimals) hold the current values as
// text; body.dataset.ready = "true" once the first values are shown.
"use strict";

(() => {
    const { fixed, show, el, setText, age, clock, dateTime } = SP;
    const $ = (id) => document.getElementById(id);
    const parts = location.pathname.split("/").filter(Boolean); // ["support", pc, id]
    const pc = decodeURIComponent(parts[1] || "");
    const id = Number(parts[2]);
    const api = `/api/supports/${encodeURIComponent(pc)}/${id}`;
    setText($("sid"), String(id));
    setText($("spc"), pc);
    document.title = `shieldpose support ${id} (${pc})`;

    function showSupport(s, nowNs) {
        const current = $("current");
        if (!s) {
            current.dataset.state = "offline";
            setText($("state"), "not reported");
            $("state").dataset.state = "offline";
            return;
        }
        current.dataset.state = s.state;
        $("state").dataset.state = s.state;
        setText($("state"), s.state);
        for (const big of current.querySelectorAll(".big")) big.dataset.state = s.state;
        setText($("height-mm"), show(s.height_mm, 1));
        setText($("pitch-deg"), show(s.pitch_deg, 2));
        setText($("columns"), `${show(s.front_column_mm, 1)} / ${show(s.rear_column_mm, 1)} mm`);
        setText($("pressures"), `${show(s.front_pressure_mpa, 2)} / ${show(s.rear_pressure_mpa, 2)} MPa`);
        setText($("roof-load"), `${show(s.roof_load_kn, 0)} kN`);
        setText($("flags"), s.status.length ? s.status.join(" ") : "none");
        setText($("solver"), s.solver_outcome);
        setText($("support-alarms"), s.alarms.length ? s.alarms.join(" ") : "none");
        const ageMs = nowNs && s.received_ns ? (nowNs - s.received_ns) / 1e6 : NaN;
        setText($("sample"), `cycle ${s.cycle}, received ${clock(s.received_ns)} (${age(ageMs)} ago)` + (s.conflict ? "; ID CONFLICT: another PC reports this id" : ""));
        if (fixed(s.height_mm, 1) !== "" && document.body.dataset.ready !== "true") document.body.dataset.ready = "true";
    }

    // ---- history plots ------------------------------------------------------------------
    const SVG = "http://www.w3.org/2000/svg";
    function svg(tag, attrs) {
        const e = document.createElementNS(SVG, tag);
        for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, String(v));
        return e;
    }
    function niceStep(span, n) {
        const raw = span / n;
        const mag = Math.pow(10, Math.floor(Math.log10(raw)));
        for (const m of [1, 2, 2.5, 5, 10]) if (raw <= m * mag) return m * mag;
        return 10 * mag;
    }

    // plot(box, points, opts): mean line and min..max band of opts.key over time; a gap of more
    // than 3x the typical spacing (or a missing value) breaks the line.
    function plot(box, points, fromNs, toNs, opts) {
        const W = Math.max(300, box.clientWidth || 900);
        const H = Math.max(120, box.clientHeight || 240);
        const m = { l: 60, r: 12, t: 18, b: 22 };
        const root = svg("svg", { viewBox: `0 0 ${W} ${H}`, preserveAspectRatio: "none" });
        const title = svg("text", { x: m.l, y: 12, class: "title" });
        title.textContent = opts.title;
        root.append(title);
        const pts = points.filter((p) => typeof p[opts.key] === "number");
        if (!pts.length) {
            const t = svg("text", { x: W / 2, y: H / 2, "text-anchor": "middle", class: "none" });
            t.textContent = "no history in this window";
            root.append(t);
            box.replaceChildren(root);
            return;
        }
        let lo = Infinity;
        let hi = -Infinity;
        for (const p of pts) {
            lo = Math.min(lo, p[opts.min] ?? p[opts.key]);
            hi = Math.max(hi, p[opts.max] ?? p[opts.key]);
        }
        if (hi - lo < opts.minSpan) {
            const c = (hi + lo) / 2;
            lo = c - opts.minSpan / 2;
            hi = c + opts.minSpan / 2;
        }
        const pad = (hi - lo) * 0.08;
        lo -= pad;
        hi += pad;
        const t0 = fromNs / 1e6;
        const t1 = Math.max(toNs / 1e6, t0 + 1);
        const x = (ns) => m.l + ((ns / 1e6 - t0) / (t1 - t0)) * (W - m.l - m.r);
        const y = (v) => m.t + (1 - (v - lo) / (hi - lo)) * (H - m.t - m.b);
        // grid and labels
        const step = niceStep(hi - lo, 5);
        for (let v = Math.ceil(lo / step) * step; v <= hi; v += step) {
            root.append(svg("line", { x1: m.l, x2: W - m.r, y1: y(v), y2: y(v), class: "grid" }));
            const t = svg("text", { x: m.l - 6, y: y(v) + 4, "text-anchor": "end", class: "label" });
            t.textContent = v.toFixed(opts.axisDecimals);
            root.append(t);
        }
        const tStepMs = niceStep(t1 - t0, 6);
        const niceMs = [60e3, 120e3, 300e3, 600e3, 900e3, 1800e3, 3600e3, 7200e3, 10800e3, 21600e3, 43200e3, 86400e3].find((s) => s >= tStepMs) || tStepMs;
        for (let t = Math.ceil(t0 / niceMs) * niceMs; t <= t1; t += niceMs) {
            const xx = x(t * 1e6);
            root.append(svg("line", { x1: xx, x2: xx, y1: m.t, y2: H - m.b, class: "grid" }));
            const label = svg("text", { x: xx, y: H - 6, "text-anchor": "middle", class: "label" });
            const d = new Date(t);
            label.textContent = `${String(d.getHours()).padStart(2, "0")}:${String(d.getMinutes()).padStart(2, "0")}`;
            root.append(label);
        }
        // segments split at gaps
        const gaps = [];
        for (let i = 1; i < pts.length; i++) gaps.push(pts[i].t_ns - pts[i - 1].t_ns);
        const typical = gaps.length ? gaps.slice().sort((a, b) => a - b)[Math.floor(gaps.length / 2)] : 0;
        const segments = [];
        let seg = [];
        for (let i = 0; i < pts.length; i++) {
            if (i > 0 && typical > 0 && pts[i].t_ns - pts[i - 1].t_ns > 3 * typical + 1e9) {
                segments.push(seg);
                seg = [];
            }
            seg.push(pts[i]);
        }
        segments.push(seg);
        for (const s of segments) {
            if (opts.min && s.length > 1) {
                const upper = s.map((p) => `${x(p.t_ns).toFixed(1)},${y(p[opts.max] ?? p[opts.key]).toFixed(1)}`);
                const lower = s.map((p) => `${x(p.t_ns).toFixed(1)},${y(p[opts.min] ?? p[opts.key]).toFixed(1)}`).reverse();
                root.append(svg("polygon", { points: upper.concat(lower).join(" "), class: "band" }));
            }
            const line = s.map((p) => `${x(p.t_ns).toFixed(1)},${y(p[opts.key]).toFixed(1)}`).join(" ");
            if (s.length === 1) root.append(svg("circle", { cx: x(s[0].t_ns), cy: y(s[0][opts.key]), r: 2.5, class: "line" }));
            else root.append(svg("polyline", { points: line, class: "line" }));
        }
        box.replaceChildren(root);
    }

    let historyTimer = null;
    async function loadHistory() {
        const minutes = Number($("minutes").value) || 60;
        clearTimeout(historyTimer);
        try {
            const r = await fetch(`${api}/history?minutes=${minutes}`, { cache: "no-store" });
            const h = await r.json();
            if (!r.ok) throw new Error(h.error || `HTTP ${r.status}`);
            const n = h.points.reduce((a, p) => a + p.samples, 0);
            setText($("history-info"), `${h.points.length} points from ${n} stored samples, ${dateTime(h.from_ns)} to ${clock(h.to_ns)}`);
            plot($("plot-height"), h.points, h.from_ns, h.to_ns, { key: "height_mm", min: "height_min_mm", max: "height_max_mm", title: "height (mm)", minSpan: 20, axisDecimals: 0 });
            plot($("plot-pitch"), h.points, h.from_ns, h.to_ns, { key: "pitch_deg", min: "pitch_min_deg", max: "pitch_max_deg", title: "canopy pitch (\u00b0, head-up positive)", minSpan: 0.5, axisDecimals: 2 });
        } catch (e) {
            setText($("history-info"), `history unavailable: ${e.message}`);
        }
        historyTimer = setTimeout(loadHistory, minutes <= 60 ? 15000 : 60000);
    }
    $("minutes").addEventListener("change", loadHistory);
    window.addEventListener("resize", () => {
        clearTimeout(historyTimer);
        historyTimer = setTimeout(loadHistory, 300);
    });

    // ---- current values -----------------------------------------------------------------
    fetch(api, { cache: "no-store" })
        .then((r) => (r.ok ? r.json() : null))
        .then((s) => {
            if (s && document.body.dataset.ready !== "true") showSupport(s, Date.now() * 1e6);
        })
        .catch(() => {});
    SP.live((doc) => {
        setText($("clock"), clock(doc.now_ns));
        const s = doc.supports.find((x) => x.pc === pc && x.support_id === id);
        showSupport(s, doc.now_ns);
    });
    loadHistory();
})();
