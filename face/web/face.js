// shieldpose face: the live face profile (/). Renders every snapshot pushed on /api/events.
//
// DOM contract (tests/face/browser/check.mjs relies on it; keep exactly):
//   support element: data-support-id, data-pc, data-height-mm (1 decimal, "" without geometry),
//                    data-pitch-deg (2 decimals, "" without geometry), data-state ok|alarm|stale|offline
//   PC element:      data-pc-status="<pc>" data-online="true|false"
//   alarm list:      #alarms, rows with data-alarm-rule, data-support-id, data-pc
//   body:            dataset.ready = "true" after the first snapshot is rendered
// Nothing else outside #alarms carries data-support-id.
"use strict";

(() => {
    const { fixed, show, el, setAttr, setText, age, micros, clock, dateTime } = SP;
    const $ = (id) => document.getElementById(id);
    const supportsBox = $("supports");
    const axisBox = $("axis");
    const info = $("info");
    const supportEls = new Map(); // "pc/id" -> element
    const pcEls = new Map(); // pc -> element
    let order = ""; // keys in display order, to know when to re-order
    let scale = null; // { lo, hi } of the height axis in mm
    let lastDoc = null;
    let hovered = null;

    // Height axis: rounded to 250 mm steps around the heights shown, kept while they fit, so
    // bars do not rescale with every millimetre.
    function updateScale(supports) {
        const hs = supports.map((s) => s.height_mm).filter((h) => typeof h === "number" && Number.isFinite(h));
        if (hs.length === 0) {
            if (!scale) scale = { lo: 0, hi: 3000 };
            return;
        }
        const min = Math.min(...hs);
        const max = Math.max(...hs);
        const fits = scale && min >= scale.lo && max <= scale.hi && scale.hi - scale.lo <= Math.max(1000, 3 * (max - min) + 500);
        if (fits) return;
        let lo = Math.floor((min - 100) / 250) * 250;
        let hi = Math.ceil((max + 100) / 250) * 250;
        if (hi - lo < 500) hi = lo + 500;
        lo = Math.max(0, lo);
        scale = { lo, hi };
        axisBox.replaceChildren();
        const steps = 4;
        for (let i = 0; i <= steps; i++) {
            const v = lo + ((hi - lo) * i) / steps;
            const span = el("span", { text: `${Math.round(v)}` });
            span.style.top = `${100 - (100 * i) / steps}%`;
            axisBox.append(span);
        }
    }

    function supportKey(s) {
        return `${s.pc}/${s.support_id}`;
    }

    function makeSupport(s) {
        const a = el(
            "a",
            { class: "support", href: `/support/${encodeURIComponent(s.pc)}/${s.support_id}` },
            el("div", { class: "col" }, el("div", { class: "bar" }, el("div", { class: "tick" })), el("div", { class: "flag" })),
            el("div", { class: "sid", text: String(s.support_id) }),
        );
        a.addEventListener("mouseenter", () => {
            hovered = supportKey(s);
            showInfo();
        });
        a.addEventListener("mouseleave", () => {
            hovered = null;
            showInfo();
        });
        return a;
    }

    function showInfo() {
        const s = hovered && lastDoc ? lastDoc.supports.find((x) => supportKey(x) === hovered) : null;
        if (!s) {
            setText(info, "Point at a support for its values; click it for its history.");
            return;
        }
        const flags = s.status.filter((f) => f !== "HELD");
        setText(
            info,
            `Support ${s.support_id} (${s.pc}) ${s.state}: height ${show(s.height_mm, 1)} mm, pitch ${show(s.pitch_deg, 2)}\u00b0, ` +
                `columns ${show(s.front_column_mm, 1)} / ${show(s.rear_column_mm, 1)} mm, ` +
                `pressures ${show(s.front_pressure_mpa, 1)} / ${show(s.rear_pressure_mpa, 1)} MPa, roof load ${show(s.roof_load_kn, 0)} kN, ` +
                `solver ${s.solver_outcome}` +
                (flags.length ? `, flags ${flags.join(" ")}` : "") +
                (s.alarms.length ? `, alarms ${s.alarms.join(" ")}` : "") +
                (s.conflict ? ", ID CONFLICT: another PC reports this id" : ""),
        );
    }

    function renderSupports(doc) {
        updateScale(doc.supports);
        const seen = new Set();
        const keys = [];
        for (const s of doc.supports) {
            const key = supportKey(s);
            seen.add(key);
            keys.push(key);
            let e = supportEls.get(key);
            if (!e) {
                e = makeSupport(s);
                supportEls.set(key, e);
            }
            setAttr(e, "data-support-id", s.support_id);
            setAttr(e, "data-pc", s.pc);
            setAttr(e, "data-height-mm", fixed(s.height_mm, 1));
            setAttr(e, "data-pitch-deg", fixed(s.pitch_deg, 2));
            setAttr(e, "data-state", s.state);
            const flagged = s.status.some((f) => f !== "HELD");
            e.classList.toggle("flagged", flagged);
            e.classList.toggle("conflict", !!s.conflict);
            setAttr(e, "title", `${s.support_id} (${s.pc}): ${show(s.height_mm, 1)} mm, ${show(s.pitch_deg, 2)}\u00b0, ${s.state}`);
            const bar = e.firstChild.firstChild;
            const h = s.height_mm;
            const frac = typeof h === "number" && Number.isFinite(h) ? Math.min(1, Math.max(0, (h - scale.lo) / (scale.hi - scale.lo))) : 0;
            const height = `${(frac * 100).toFixed(2)}%`;
            if (bar.style.height !== height) bar.style.height = height;
            const tick = bar.firstChild;
            const p = s.pitch_deg;
            const rot = typeof p === "number" && Number.isFinite(p) ? `rotate(${(-3 * p).toFixed(2)}deg)` : "";
            if (tick.style.transform !== rot) tick.style.transform = rot;
            tick.style.display = rot ? "" : "none";
        }
        for (const [key, e] of supportEls) {
            if (!seen.has(key)) {
                e.remove();
                supportEls.delete(key);
            }
        }
        const joined = keys.join("|");
        if (joined !== order) {
            supportsBox.replaceChildren(...keys.map((k) => supportEls.get(k)));
            order = joined;
        }
        const c = doc.counts;
        $("counts").replaceChildren(
            el("span", { text: `${c.total} supports` }),
            el("span", { "data-state": "ok", text: `${c.ok} ok` }),
            el("span", { "data-state": "alarm", text: `${c.alarm} alarm` }),
            el("span", { "data-state": "stale", text: `${c.stale} stale` }),
            el("span", { "data-state": "offline", text: `${c.offline} offline` }),
        );
        showInfo();
    }

    function range(ids) {
        if (!ids.length) return "no supports";
        // Compress 1,2,3,5 to "1-3, 5".
        const parts = [];
        let start = ids[0];
        let prev = ids[0];
        for (const id of ids.slice(1).concat([null])) {
            if (id !== null && id === prev + 1) {
                prev = id;
                continue;
            }
            parts.push(start === prev ? `${start}` : `${start}\u2013${prev}`);
            start = prev = id;
        }
        return `supports ${parts.join(", ")}`;
    }

    function renderPcs(doc) {
        const seen = new Set();
        const box = $("pcs");
        const els = [];
        for (const p of doc.pcs) {
            seen.add(p.pc);
            let e = pcEls.get(p.pc);
            if (!e) {
                e = el("div", { class: "pc" }, el("span", { class: "badge" }), el("b", { text: p.pc }), el("span", { class: "what dim" }));
                pcEls.set(p.pc, e);
            }
            setAttr(e, "data-pc-status", p.pc);
            setAttr(e, "data-online", p.online ? "true" : "false");
            e.classList.toggle("stale", p.online && p.stale);
            setText(e.children[0], p.online ? (p.stale ? "stale" : "online") : "offline");
            const since = p.since_ns ? ` since ${clock(p.since_ns)}` : "";
            const data = p.attitude_age_ms === null ? "no data yet" : `data ${age(p.attitude_age_ms)} ago`;
            const alarms = p.active_alarms ? `, ${p.active_alarms} alarm${p.active_alarms > 1 ? "s" : ""}` : "";
            setText(e.children[2], `${range(p.support_ids)}, ${data}${alarms}${since}`);
            els.push(e);
        }
        for (const [pc, e] of pcEls) {
            if (!seen.has(pc)) {
                e.remove();
                pcEls.delete(pc);
            }
        }
        if (els.some((e, i) => box.children[i] !== e) || box.children.length !== els.length) box.replaceChildren(...els);
        const conflicts = doc.conflicts.map((c) => `support ${c.support_id} reported by ${c.pcs.join(" and ")}`);
        setText($("conflicts"), conflicts.length ? `ID conflict: ${conflicts.join("; ")}` : "");
        if (doc.rejected_pcs) setText($("conflicts"), `${$("conflicts").textContent} ${doc.rejected_pcs} messages from PCs beyond the table size ignored`);
    }

    function renderAlarms(doc) {
        const rows = doc.alarms.map((a) =>
            el(
                "tr",
                { "data-alarm-rule": a.rule, "data-support-id": a.support_id, "data-pc": a.pc },
                el("td", { text: a.rule }),
                el("td", { class: "num" }, a.support_id ? el("a", { href: `/support/${encodeURIComponent(a.pc)}/${a.support_id}`, text: String(a.support_id) }) : "face"),
                el("td", { text: a.pc }),
                el("td", { class: "num", text: show(a.value, 2) }),
                el("td", { class: "num", text: show(a.limit, 2) }),
                el("td", { text: dateTime(a.raised_ns) }),
            ),
        );
        if (!rows.length) rows.push(el("tr", { class: "empty" }, el("td", { colspan: 6, text: "no active alarm" })));
        // Replace only when the content changed, so that a selection or hover survives.
        const box = $("alarms");
        const sig = JSON.stringify(doc.alarms.map((a) => [a.pc, a.rule, a.support_id, a.raised_ns, a.value]));
        if (box.dataset.sig !== sig) {
            box.replaceChildren(...rows);
            box.dataset.sig = sig;
        }
    }

    function renderMetrics(doc) {
        const rows = doc.pcs.map((p) => {
            const l = p.link;
            const st = p.stats;
            const daemon = st
                ? `${Math.round(st.frames_per_s)} frames/s, cycle p99 ${micros(st.cycle_work_us.p99)}, ${st.deadline_misses_total} deadline misses`
                : "no stats yet";
            const lat = l.latency_us;
            return el(
                "tr",
                {},
                el("td", { text: p.pc }),
                el("td", { class: "num", text: String(l.received) }),
                el("td", { class: l.lost ? "num warn" : "num", text: String(l.lost) }),
                el("td", { class: "num", text: String(l.out_of_order) }),
                el("td", { class: "num", text: lat.samples ? micros(lat.p50_us) : "\u2013" }),
                el("td", { class: "num", text: lat.samples ? micros(lat.p99_us) : "\u2013" }),
                el("td", { class: "num", text: lat.samples ? micros(lat.max_us) : "\u2013" }),
                el("td", { class: l.decode_errors ? "num bad" : "num", title: l.last_decode_error || "", text: String(l.decode_errors) }),
                el("td", { class: "dim wrap", text: daemon + (lat.negative ? `; PC clock ahead in ${lat.negative} samples` : "") }),
            );
        });
        if (!rows.length) rows.push(el("tr", { class: "empty" }, el("td", { colspan: 9, text: "no support PC seen yet" })));
        $("metrics").replaceChildren(...rows);
        const s = doc.store;
        setText(
            $("store"),
            s
                ? `History: ${s.attitude_rows} attitude rows, ${s.alarm_rows} alarm transitions, ${s.pc_event_rows} PC events written; ` +
                      `${s.pruned_rows} pruned` +
                      (s.dropped ? `; ${s.dropped} DROPPED (database too slow)` : "") +
                      (s.write_errors ? `; ${s.write_errors} write errors` : "")
                : "No history store.",
        );
    }

    function render(doc) {
        lastDoc = doc;
        setText($("face-name"), doc.face);
        document.title = `shieldpose ${doc.face}`;
        setText($("clock"), clock(doc.now_ns));
        renderPcs(doc);
        renderSupports(doc);
        renderAlarms(doc);
        renderMetrics(doc);
        if (document.body.dataset.ready !== "true") document.body.dataset.ready = "true";
    }

    SP.live(render);
})();
