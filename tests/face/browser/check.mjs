// Headless Chromium against the surface page (tests/face/run.sh runs it inside the `surface`
// network namespace). Debian's /usr/bin/chromium driven by playwright-core: never a downloaded
// browser.
//
//   node check.mjs --url URL --expect published.json --out DIR
//                  [--offline-pc PC] [--limit-s 3] [--support-page PC/ID]... [--no-api]
//
// published.json (written by tests/face/published.py from `shieldpose log` inside each PC
// namespace): { "supports": { "<id>": { "pc", "height_mm", "pitch_deg", "alarm" } }, "pcs": [...] }
//
// Checks, one `PASS name detail` / `FAIL name detail` line each:
//   ready          document.body.dataset.ready === "true" after the first snapshot
//   pcs-online     every PC's [data-pc-status] has data-online="true"
//   support-<id>   [data-support-id] of every published support: data-pc, data-height-mm within
//                  0.05 mm and data-pitch-deg within 0.005 deg of the published value (the page
//                  shows 1 and 2 decimals: half a display unit), data-state ok, or alarm where the
//                  support is in an alarm-worthy state
//   alarms         #alarms has a row (data-alarm-rule, data-support-id, data-pc) per expected alarm
//   support-page   /support/<pc>/<id>: #height-mm and #pitch-deg within the same tolerances
//   api            /api/face, /api/pcs, /api/metrics answer 200 with JSON
//   offline        (--offline-pc) the orchestrator kills that PC's bridge; the page shows the PC
//                  offline (data-online="false", its supports data-state="offline") within
//                  --limit-s seconds of the kill, the other PCs stay online
//   online         the orchestrator restarts the bridge; the PC is back online and its supports'
//                  values match again within --limit-s seconds of the restart
//
// Orchestrator protocol (stdin/stdout): the script prints `@@ KILL <pc>` / `@@ RESTART <pc>`
// and waits for one line `done <epoch ms>` (when the kill / start happened). Screenshots:
// DIR/face.png, DIR/support-<pc>-<id>.png, DIR/face-offline.png, DIR/face-online-again.png.
// Exit status: 0 all checks passed, 1 a check failed, 2 usage or browser start-up error.

import { chromium } from "playwright-core";
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { createInterface } from "node:readline";

// Display resolution of the page: 1 decimal for heights, 2 for pitches. A shown value is the
// published one rounded, so it is within half a display unit. The 1e-9 only absorbs the
// binary representation of the decimal text (0.05 itself is not exact in binary); it is not a
// tolerance on the value.
const TOL_HEIGHT_MM = 0.05;
const TOL_PITCH_DEG = 0.005;
const REPR_EPS = 1e-9;

// Flags Chromium needs on this closed network (no update, sync, component or QUIC traffic).
const CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-proxy-server",
];

function parseArgs(argv) {
    const a = { supportPages: [], limitS: 3, api: true };
    for (let i = 0; i < argv.length; i++) {
        const k = argv[i];
        const v = () => {
            if (i + 1 >= argv.length) usage(`${k} needs a value`);
            return argv[++i];
        };
        if (k === "--url") a.url = v().replace(/\/$/, "");
        else if (k === "--expect") a.expect = v();
        else if (k === "--out") a.out = v();
        else if (k === "--offline-pc") a.offlinePc = v();
        else if (k === "--limit-s") a.limitS = Number(v());
        else if (k === "--support-page") a.supportPages.push(v());
        else if (k === "--no-api") a.api = false;
        else usage(`unknown argument ${k}`);
    }
    if (!a.url || !a.expect || !a.out) usage("--url, --expect and --out are required");
    if (!(a.limitS > 0)) usage("--limit-s must be positive");
    return a;
}

function usage(msg) {
    console.error(`check.mjs: ${msg}`);
    console.error("usage: node check.mjs --url URL --expect published.json --out DIR [--offline-pc PC] [--limit-s S] [--support-page PC/ID]... [--no-api]");
    process.exit(2);
}

const args = parseArgs(process.argv.slice(2));
const expect = JSON.parse(readFileSync(args.expect, "utf8"));
const supports = Object.entries(expect.supports).map(([id, s]) => ({ id, ...s }));
const pcs = expect.pcs ?? [...new Set(supports.map((s) => s.pc))];

let failed = 0;
let passed = 0;
function result(ok, name, detail) {
    if (ok) passed++;
    else failed++;
    console.log(`${ok ? "PASS" : "FAIL"} ${name} ${detail}`);
}
const log = (msg) => console.log(`browser: ${msg}`);

const stdinLines = createInterface({ input: process.stdin })[Symbol.asyncIterator]();
// ask(WHAT): one orchestrator round trip; returns the epoch ms it reports.
async function ask(what) {
    console.log(`@@ ${what}`);
    const { value, done } = await stdinLines.next();
    const m = done ? null : /^done (\d+(?:\.\d+)?)$/.exec(value.trim());
    if (!m) throw new Error(`orchestrator did not answer '${what}' (got ${done ? "EOF" : JSON.stringify(value)})`);
    return Number(m[1]);
}

// What the face page shows: every support element and PC status, read in one go.
async function readFace(page) {
    return page.evaluate(() => {
        const sup = {};
        for (const el of document.querySelectorAll("[data-support-id][data-state]")) {
            if (el.closest("#alarms")) continue; // alarm rows carry data-support-id too
            sup[el.dataset.supportId] = {
                pc: el.dataset.pc,
                height: el.dataset.heightMm,
                pitch: el.dataset.pitchDeg,
                state: el.dataset.state,
            };
        }
        const pcs = {};
        for (const el of document.querySelectorAll("[data-pc-status]")) pcs[el.dataset.pcStatus] = el.dataset.online;
        const alarms = [...document.querySelectorAll("#alarms [data-alarm-rule]")].map((el) => ({
            rule: el.dataset.alarmRule,
            support: el.dataset.supportId,
            pc: el.dataset.pc,
        }));
        return { sup, pcs, alarms, ready: document.body?.dataset.ready };
    });
}

const decimals = (text) => (/^-?\d+(?:\.(\d+))?$/.exec(text ?? "")?.[1] ?? "").length;

// compareSupport(shown, want): null if it matches, else what differs.
function compareSupport(shown, want) {
    if (!shown) return "not on the page";
    const bad = [];
    if (shown.pc !== want.pc) bad.push(`data-pc=${shown.pc} (want ${want.pc})`);
    const h = Number(shown.height);
    const p = Number(shown.pitch);
    const dh = Math.abs(h - want.height_mm);
    const dp = Math.abs(p - want.pitch_deg);
    if (!(dh <= TOL_HEIGHT_MM + REPR_EPS)) bad.push(`height ${shown.height} vs ${want.height_mm} (|d| ${dh.toFixed(4)} > ${TOL_HEIGHT_MM})`);
    if (!(dp <= TOL_PITCH_DEG + REPR_EPS)) bad.push(`pitch ${shown.pitch} vs ${want.pitch_deg} (|d| ${dp.toFixed(5)} > ${TOL_PITCH_DEG})`);
    if (decimals(shown.height) !== 1) bad.push(`data-height-mm '${shown.height}' is not 1 decimal`);
    if (decimals(shown.pitch) !== 2) bad.push(`data-pitch-deg '${shown.pitch}' is not 2 decimals`);
    const wantState = want.alarm ? "alarm" : "ok";
    if (shown.state !== wantState) bad.push(`data-state=${shown.state} (want ${wantState})`);
    return bad.length ? bad.join(", ") : null;
}

// waitFor(page, fn, arg, timeoutMs): polls fn in the page every 25 ms; the epoch ms in node
// when it first held, or null on timeout.
async function waitFor(page, fn, arg, timeoutMs) {
    try {
        await page.waitForFunction(fn, arg, { polling: 25, timeout: timeoutMs });
        return Date.now();
    } catch (e) {
        if (e.name === "TimeoutError") return null;
        throw e;
    }
}

const numberIn = (text) => Number(/-?\d+(?:\.\d+)?/.exec(text ?? "")?.[0] ?? NaN);

async function main() {
    const userDataDir = mkdtempSync(join(tmpdir(), "shieldpose-face-chromium-"));
    let context;
    try {
        context = await chromium.launchPersistentContext(userDataDir, {
            executablePath: "/usr/bin/chromium",
            headless: true,
            args: CHROMIUM_FLAGS,
            viewport: { width: 1600, height: 1000 },
            timeout: 60_000,
        });
    } catch (e) {
        console.error(`check.mjs: cannot start /usr/bin/chromium: ${e.message}`);
        rmSync(userDataDir, { recursive: true, force: true });
        process.exit(2);
    }
    try {
        const page = context.pages()[0] ?? (await context.newPage());
        page.on("console", (m) => { if (m.type() === "error") log(`page console error: ${m.text()}`); });
        page.on("pageerror", (e) => log(`page error: ${e.message}`));
        log(`chromium ${context.browser()?.version() ?? "(persistent context)"}; opening ${args.url}/`);
        const t0 = Date.now();
        await page.goto(`${args.url}/`, { waitUntil: "domcontentloaded", timeout: 15_000 });
        const readyAt = await waitFor(page, () => document.body?.dataset.ready === "true", null, 15_000);
        result(readyAt !== null, "ready", readyAt !== null ? `body[data-ready=true] ${((readyAt - t0) / 1000).toFixed(2)} s after navigation` : "body never got data-ready=true within 15 s");
        if (readyAt === null) {
            await page.screenshot({ path: join(args.out, "face.png"), fullPage: true });
            return;
        }

        // All published supports rendered (the first snapshot may come PC by PC).
        await waitFor(page, (ids) => ids.every((id) => document.querySelector(`[data-support-id="${id}"][data-height-mm]`)), supports.map((s) => s.id), 10_000);
        // Alarms are debounced (500 ms) on the PCs: give the expected rows time to arrive.
        const wantAlarms = supports.filter((s) => s.alarm);
        await waitFor(page, (want) => want.every((w) => document.querySelector(`#alarms [data-alarm-rule="${w.alarm}"][data-support-id="${w.id}"][data-pc="${w.pc}"]`)), wantAlarms, 10_000);
        const face = await readFace(page);
        const offPcs = pcs.filter((pc) => face.pcs[pc] !== "true");
        result(offPcs.length === 0, "pcs-online", offPcs.length === 0 ? `${pcs.map((pc) => `${pc}=${face.pcs[pc]}`).join(" ")}` : `not online: ${offPcs.map((pc) => `${pc}=${face.pcs[pc] ?? "missing"}`).join(" ")}`);
        for (const s of supports) {
            const shown = face.sup[s.id];
            const bad = compareSupport(shown, s);
            result(bad === null, `support-${s.id}`, bad ?? `${s.pc} height ${shown.height} (published ${s.height_mm.toFixed(4)}) pitch ${shown.pitch} (published ${s.pitch_deg.toFixed(5)}) state ${shown.state}`);
        }
        const extra = Object.keys(face.sup).filter((id) => !expect.supports[id]);
        result(extra.length === 0, "no-extra-supports", extra.length === 0 ? `${Object.keys(face.sup).length} supports on the page, as published` : `on the page but not published: ${extra.join(",")}`);
        const missing = wantAlarms.filter((w) => !face.alarms.some((a) => a.rule === w.alarm && a.support === w.id && a.pc === w.pc));
        result(missing.length === 0, "alarms", missing.length === 0 ? `${wantAlarms.map((w) => `${w.alarm}@${w.pc}/${w.id}`).join(" ")} listed (${face.alarms.length} rows)` : `missing rows: ${missing.map((w) => `${w.alarm}@${w.pc}/${w.id}`).join(" ")}; shown: ${JSON.stringify(face.alarms)}`);
        await page.screenshot({ path: join(args.out, "face.png"), fullPage: true });
        log(`screenshot ${join(args.out, "face.png")}`);

        for (const sp of args.supportPages) {
            const [pc, id] = sp.split("/");
            const want = expect.supports[id];
            const sub = await context.newPage();
            await sub.goto(`${args.url}/support/${pc}/${id}`, { waitUntil: "domcontentloaded", timeout: 15_000 });
            const seen = await waitFor(sub, () => !Number.isNaN(parseFloat(document.querySelector("#height-mm")?.textContent)) && !Number.isNaN(parseFloat(document.querySelector("#pitch-deg")?.textContent)), null, 10_000);
            const texts = await sub.evaluate(() => [document.querySelector("#height-mm")?.textContent, document.querySelector("#pitch-deg")?.textContent]);
            const h = numberIn(texts[0]);
            const p = numberIn(texts[1]);
            const ok = seen !== null && want && Math.abs(h - want.height_mm) <= TOL_HEIGHT_MM + REPR_EPS && Math.abs(p - want.pitch_deg) <= TOL_PITCH_DEG + REPR_EPS;
            result(ok, `support-page-${pc}-${id}`, `#height-mm '${texts[0]?.trim()}' (published ${want?.height_mm.toFixed(4)}) #pitch-deg '${texts[1]?.trim()}' (published ${want?.pitch_deg.toFixed(5)})`);
            await sub.screenshot({ path: join(args.out, `support-${pc}-${id}.png`), fullPage: true });
            log(`screenshot ${join(args.out, `support-${pc}-${id}.png`)}`);
            await sub.close();
        }

        if (args.api) {
            for (const path of ["/api/face", "/api/pcs", "/api/metrics"]) {
                const r = await context.request.get(`${args.url}${path}`, { timeout: 10_000 });
                let body = null;
                try { body = await r.json(); } catch { /* not JSON */ }
                result(r.status() === 200 && body !== null, `api${path.replace("/api", "").replaceAll("/", "-")}`, `${path}: HTTP ${r.status()}${body === null ? ", not JSON" : `, JSON ${Array.isArray(body) ? `array[${body.length}]` : `{${Object.keys(body).slice(0, 8).join(",")}}`}`}`);
            }
        }

        if (args.offlinePc) {
            const pc = args.offlinePc;
            const others = pcs.filter((p) => p !== pc);
            const mine = supports.filter((s) => s.pc === pc).map((s) => s.id);
            const limitMs = args.limitS * 1000;
            const killedAt = await ask(`KILL ${pc}`);
            const offAt = await waitFor(page, ({ pc, mine }) =>
                document.querySelector(`[data-pc-status="${pc}"]`)?.dataset.online === "false" &&
                mine.every((id) => document.querySelector(`[data-support-id="${id}"]:not(#alarms *)`)?.dataset.state === "offline"),
            { pc, mine }, limitMs + 7_000);
            const offS = offAt === null ? null : (offAt - killedAt) / 1000;
            const after = await readFace(page);
            const othersOk = others.every((p) => after.pcs[p] === "true");
            result(offS !== null && offS <= args.limitS && othersOk, "offline",
                `${pc} bridge killed: ${offS === null ? `page did not show ${pc} offline within ${(limitMs + 7_000) / 1000} s` : `page showed ${pc} offline (and its ${mine.length} supports) after ${offS.toFixed(2)} s (limit ${args.limitS} s)`}; ${others.map((p) => `${p} online=${after.pcs[p]}`).join(" ")}`);
            console.log(`TIMING offline_s=${offS === null ? "none" : offS.toFixed(3)}`);
            await page.screenshot({ path: join(args.out, "face-offline.png"), fullPage: true });

            const startedAt = await ask(`RESTART ${pc}`);
            const want = supports.filter((s) => s.pc === pc);
            const onAt = await waitFor(page, ({ pc, want, th, tp }) => {
                if (document.querySelector(`[data-pc-status="${pc}"]`)?.dataset.online !== "true") return false;
                return want.every((w) => {
                    const el = document.querySelector(`[data-support-id="${w.id}"]:not(#alarms *)`);
                    return el && el.dataset.state !== "offline" && el.dataset.state !== "stale" &&
                        Math.abs(Number(el.dataset.heightMm) - w.height_mm) <= th && Math.abs(Number(el.dataset.pitchDeg) - w.pitch_deg) <= tp;
                });
            }, { pc, want, th: TOL_HEIGHT_MM + REPR_EPS, tp: TOL_PITCH_DEG + REPR_EPS }, 30_000);
            const onS = onAt === null ? null : (onAt - startedAt) / 1000;
            result(onS !== null && onS <= args.limitS, "online",
                `${pc} bridge restarted: ${onS === null ? "page did not show it online with matching values within 30 s" : `page showed ${pc} online with its values after ${onS.toFixed(2)} s (limit ${args.limitS} s)`}`);
            console.log(`TIMING online_s=${onS === null ? "none" : onS.toFixed(3)}`);
            if (onAt !== null) {
                const again = await readFace(page);
                for (const s of want) {
                    const bad = compareSupport(again.sup[s.id], s);
                    if (bad) result(false, `support-${s.id}-after-restart`, bad);
                }
            }
            await page.screenshot({ path: join(args.out, "face-online-again.png"), fullPage: true });
        }
    } finally {
        await context.close().catch(() => {});
        rmSync(userDataDir, { recursive: true, force: true });
    }
}

try {
    await main();
} catch (e) {
    result(false, "browser", `error: ${e.stack ?? e}`);
}
console.log(`browser: ${passed} checks passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
