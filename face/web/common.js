// shieldpose face: helpers shared by the face page and the support page. Plain browser
// JavaScript, no framework, no build step, nothing fetched from outside the service.
"use strict";

const SP = (() => {
    // Number as text with `d` decimals; "" for null/NaN (the API sends null for NaN).
    function fixed(v, d) {
        return typeof v === "number" && Number.isFinite(v) ? v.toFixed(d) : "";
    }
    // Like fixed, but "–" for a missing value (display text, not data attributes).
    function show(v, d) {
        const t = fixed(v, d);
        return t === "" ? "\u2013" : t;
    }
    // Element with attributes and children (strings become text nodes: never parsed as HTML).
    function el(tag, attrs, ...children) {
        const e = document.createElement(tag);
        for (const [k, v] of Object.entries(attrs || {})) {
            if (v === null || v === undefined || v === false) continue;
            if (k === "class") e.className = v;
            else if (k === "text") e.textContent = v;
            else e.setAttribute(k, v === true ? "" : String(v));
        }
        for (const c of children) if (c !== null && c !== undefined) e.append(c);
        return e;
    }
    // Sets an attribute only when it differs (keeps DOM churn low at 5 updates/s).
    function setAttr(e, k, v) {
        const s = String(v);
        if (e.getAttribute(k) !== s) e.setAttribute(k, s);
    }
    function setText(e, t) {
        const s = String(t);
        if (e.textContent !== s) e.textContent = s;
    }
    // Milliseconds as a short age: "850 ms", "12 s", "3 min", "2 h".
    function age(ms) {
        if (typeof ms !== "number" || !Number.isFinite(ms)) return "\u2013";
        if (ms < 1000) return `${Math.round(ms)} ms`;
        if (ms < 120000) return `${(ms / 1000).toFixed(ms < 10000 ? 1 : 0)} s`;
        if (ms < 7200000) return `${Math.round(ms / 60000)} min`;
        return `${(ms / 3600000).toFixed(1)} h`;
    }
    // Microseconds as a latency: "850 us", "12.3 ms", "2.1 s".
    function micros(us) {
        if (typeof us !== "number" || !Number.isFinite(us)) return "\u2013";
        if (us < 1000) return `${Math.round(us)} \u00b5s`;
        if (us < 1e6) return `${(us / 1000).toFixed(us < 1e4 ? 2 : 1)} ms`;
        return `${(us / 1e6).toFixed(2)} s`;
    }
    // Unix ns (may be imprecise beyond 2^53: fine for display) as local time of day.
    function clock(ns) {
        if (typeof ns !== "number" || ns <= 0) return "\u2013";
        const d = new Date(ns / 1e6);
        return d.toLocaleTimeString([], { hour12: false });
    }
    function dateTime(ns) {
        if (typeof ns !== "number" || ns <= 0) return "\u2013";
        const d = new Date(ns / 1e6);
        return `${d.toLocaleDateString()} ${d.toLocaleTimeString([], { hour12: false })}`;
    }
    // Live snapshots from /api/events. Calls onSnapshot(doc) for every event; shows the link
    // state in #conn (live / reconnecting / no data). EventSource reconnects by itself.
    function live(onSnapshot) {
        const conn = document.getElementById("conn");
        let last = 0;
        let source = null;
        const setConn = (cls, text) => {
            if (!conn) return;
            conn.className = `conn ${cls}`;
            setText(conn, text);
        };
        function open() {
            source = new EventSource("/api/events");
            source.addEventListener("snapshot", (ev) => {
                last = Date.now();
                setConn("live", "live");
                let doc;
                try {
                    doc = JSON.parse(ev.data);
                } catch (e) {
                    console.error("bad snapshot", e);
                    return;
                }
                try {
                    onSnapshot(doc);
                } catch (e) {
                    console.error("render failed", e);
                }
            });
            source.onerror = () => setConn("lost", "reconnecting");
        }
        open();
        // The server pushes at least every 2 s: 6 s of silence means the link is dead even if
        // the socket looks open (a proxy, a sleeping laptop); start over.
        setInterval(() => {
            if (last && Date.now() - last > 6000) {
                setConn("lost", `no data for ${age(Date.now() - last)}`);
                if (source) source.close();
                last = Date.now();
                open();
            }
        }, 1000);
    }
    return { fixed, show, el, setAttr, setText, age, micros, clock, dateTime, live };
})();
