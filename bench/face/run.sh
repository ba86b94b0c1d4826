#!/usr/bin/env bash
# Face benchmark (issue: 2 PCs x 128 supports at 10 Hz to the surface): end-to-end latency
# p50/p99/max, lost samples and CPU per bridge process, for the peer (iceoryx2 0.10's own Zenoh
# link tunnel, iox2-link-tunnel-zenoh) and shieldpose's direct bridge side by side, carrying the
# same samples in the same run. See bench/face/README.md for the peer's build and the figures.
#
#   pc1: shieldposed --instance pc1 (128 supports, candump replay at 10 Hz) -> tunnel / bridge
#   pc2: shieldposed --instance pc2 (128 supports, its own log)             -> tunnel / bridge
#   surface: tunnel re-publishes shieldpose/v1/pc{1,2}/attitude locally -> iox_latency measures
#            shieldpose face (bridge half) reports its own per-PC latency in /api/metrics
#
# The three hosts are network namespaces with private /dev/shm and /tmp (tests/face/netns.sh,
# named bench-pc1, bench-pc2, bench-surface: NETNS_PREFIX, default "bench-"), so iceoryx2 cannot
# shortcut the network. Latency = CLOCK_REALTIME at the receiver minus
# FaceAttitude.wall_clock_ns (the daemon's publish time); the namespaces share the host clock.
#
# Usage (as root, from anywhere):
#   bench/face/run.sh [--seconds 60] [--profile tuned|default] [--peer PATH] [--no-build]
#                     [--no-peer] [--no-bridge]
#     --seconds N       measurement window (default 60)
#     --profile P       peer settings (README "Flags"), each adding to the one before:
#                       default   the tunnel's defaults (polls every 100 ms, bridges every
#                                 service), zenoh's defaults plus the endpoints
#                       poll10    --poll 10 on every tunnel
#                       reactive  no polling: --allow only the attitude services, PCs woken by
#                                 the daemon's event (--listener), surface by the carrier
#                                 (--reactive)
#                       tuned     reactive + zenoh QoS on the data keys (congestion control
#                                 block, express, priority data_high) + one iceoryx2 config on
#                                 every host with the daemon's buffer/history as defaults, so
#                                 the surface's mirrored service matches (the default profile)
#     --peer PATH       the peer binary (default $PEER_BIN or
#                       /work/peer/target/release/iox2-link-tunnel-zenoh; built outside this
#                       repository, see the README)
#     --no-build        use the release binaries as they are
#     --no-peer / --no-bridge   leave one half out
#   Environment: PEER_BIN (the peer), IOX_LATENCY (the receiver, default
#   target/release/examples/iox_latency), RX_POLL_US (the receiver's poll period, default 200;
#   a slow consumer on the surface, e.g. 300000, shows what the mirror's buffer size does).
# Prints a table and writes bench/face/out/<stamp>-<profile>/ (configs, logs, peer.json,
# bridge.json, results.json); bench/face/out/results-latest.json is the last run's summary.
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
NETNS="$ROOT/tests/face/netns.sh"
# Namespaces bench-pc1, bench-pc2, bench-surface: tests/face/run.sh (the browser test) uses the
# plain names with the same script, and its `up`/`down` would kill a benchmark running beside it.
export NETNS_PREFIX=${NETNS_PREFIX-bench-}
BIN="$ROOT/target/release"
IOX_LATENCY=${IOX_LATENCY:-$BIN/examples/iox_latency}
SECONDS_WINDOW=60
PROFILE=tuned
PEER=${PEER_BIN:-/work/peer/target/release/iox2-link-tunnel-zenoh}
BUILD=1
RUN_PEER=1
RUN_BRIDGE=1
while [ $# -gt 0 ]; do
    case "$1" in
    --seconds) SECONDS_WINDOW=$2; shift 2 ;;
    --profile) PROFILE=$2; shift 2 ;;
    --peer) PEER=$2; shift 2 ;;
    --no-build) BUILD=0; shift ;;
    --no-peer) RUN_PEER=0; shift ;;
    --no-bridge) RUN_BRIDGE=0; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "run.sh: unknown argument $1" >&2; exit 2 ;;
    esac
done
case "$PROFILE" in default | poll10 | reactive | tuned) ;;
*) echo "run.sh: --profile default|poll10|reactive|tuned" >&2; exit 2 ;;
esac

OUT="$ROOT/bench/face/out/$(date -u +%Y%m%dT%H%M%SZ)-$PROFILE"
FEED="$ROOT/bench/face/out/feed"
mkdir -p "$OUT" "$FEED"
PIDS=()

cleanup() {
    local rc=$?
    trap - EXIT INT TERM
    for p in "${PIDS[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
    sleep 0.5
    "$NETNS" down
    exit $rc
}
trap cleanup EXIT INT TERM

log() { echo "[run.sh $(date -u +%H:%M:%S)] $*" >&2; }

# -- build ---------------------------------------------------------------------------------------
if [ "$BUILD" = 1 ]; then
    log "building shieldposed, shieldpose and the iox_latency example (release)"
    (cd "$ROOT" && cargo build --release -q -p shieldposed --bin shieldposed \
        && cargo build --release -q -p shieldpose-tools --bin shieldpose \
        && cargo build --release -q -p shieldpose-bridge --example iox_latency)
fi
for b in "$BIN/shieldposed" "$BIN/shieldpose" "$IOX_LATENCY"; do
    [ -x "$b" ] || { echo "run.sh: $b missing (run without --no-build)" >&2; exit 1; }
done
if [ "$RUN_PEER" = 1 ] && [ ! -x "$PEER" ]; then
    echo "run.sh: peer binary $PEER missing; build it as bench/face/README.md says, or --no-peer" >&2
    exit 1
fi

# -- feed: one candump log per PC, 128 supports (node ids 1..=128 on each PC's own bus) ---------
for i in 1 2; do
    scen="$FEED/twin-pc$i.toml"
    sed "s/^seed = .*/seed = $((6 + i))/" "$ROOT/bench/face/twin-128.toml" >"$scen.new"
    if [ ! -s "$FEED/pc$i.log" ] || ! cmp -s "$scen.new" "$scen"; then
        log "generating the pc$i feed (shieldpose twin, 128 supports, 150 s at 10 Hz)"
        "$BIN/shieldpose" twin --scenario "$scen.new" --out "$FEED/pc$i.log.new" >/dev/null
        mv "$FEED/pc$i.log.new" "$FEED/pc$i.log"
        mv "$scen.new" "$scen"
    else
        rm -f "$scen.new"
    fi
done

# -- configs -------------------------------------------------------------------------------------
for i in 1 2; do
    cat >"$OUT/shieldposed-pc$i.toml" <<EOF
# pc$i: 128 supports at 10 Hz, replaying its candump log (looped) at the recorded pace.
[face]
supports = "1-128"
[source]
kind = "candump"
path = "$FEED/pc$i.log"
pace = "recorded"
loop = true
[cycle]
period_ms = 100.0
[ipc]
max_subscribers = 8
subscriber_max_buffer = 128
history = 1
EOF
done

# Zenoh: the surface listens on both links, each PC connects to its side; no multicast scouting
# (nothing to scout in the namespaces, and the face network is point-to-point).
zenoh_qos=""
if [ "$PROFILE" = tuned ]; then
    # The tunnel's data keys (iox2/v1/channel/<service hash>/<fingerprint>): block instead of
    # dropping when the queue is full (a 64 KiB sample is fragmented into two batches and the
    # default "drop" congestion control throws whole samples away), sent at once (express, no
    # batching delay) at a priority above the liveliness/discovery traffic.
    zenoh_qos='
  qos: {
    publication: [
      {
        key_exprs: ["iox2/v1/channel/**"],
        config: { congestion_control: "block", priority: "data_high", express: true },
      },
    ],
  },'
fi
cat >"$OUT/zenoh-surface.json5" <<EOF
{
  mode: "router",
  listen: { endpoints: ["tcp/10.77.1.1:7447", "tcp/10.77.2.1:7447"] },
  scouting: { multicast: { enabled: false }, gossip: { enabled: false } },$zenoh_qos
}
EOF
for i in 1 2; do
    cat >"$OUT/zenoh-pc$i.json5" <<EOF
{
  mode: "client",
  connect: { endpoints: ["tcp/10.77.$i.1:7447"] },
  scouting: { multicast: { enabled: false } },$zenoh_qos
}
EOF
done

# iceoryx2: a tunnel creates each service it imports (on the surface) with the importing host's
# iceoryx2 *defaults*, not the exporter's settings: a subscriber buffer of 2 and no history out
# of the box. The tuned profile gives every host and process the same config with the daemon's
# settings as defaults (128 samples, history 1), so the surface's mirror matches the PC's
# service; every process finds it as ./config/iceoryx2.toml (they all run in $OUT).
if [ "$PROFILE" = tuned ]; then
    mkdir -p "$OUT/config"
    cat >"$OUT/config/iceoryx2.toml" <<EOF
# bench/face/run.sh, profile tuned: identical on pc1, pc2 and the surface.
[defaults.publish-subscribe]
subscriber-max-buffer-size = 128
publisher-history-size = 1
max-subscribers = 8
EOF
fi

# -- topology and daemons ------------------------------------------------------------------------
LOAD_START=$(cut -d' ' -f1-3 /proc/loadavg)
log "load average at start: $LOAD_START"
"$NETNS" up
# Every process runs in $OUT: ./config/iceoryx2.toml there (tuned) or iceoryx2's built-in
# defaults (no ~/.config/iceoryx2 or /etc/iceoryx2 on this machine): identical on all hosts.
cd "$OUT"
declare -A PID
if [ "$RUN_PEER" = 1 ]; then
    # shieldposed creates its attitude service with one publisher slot (its own); the tunnel
    # needs a publisher on every service it bridges ("Failed to bridge ...: OpenError::Ports"
    # otherwise), so a holder creates the service first with two slots and the daemon's other
    # settings, and the daemon opens it (open_or_create checks lower bounds only).
    for i in 1 2; do
        "$NETNS" exec "pc$i" "$IOX_LATENCY" --provide "shieldpose/v1/pc$i/attitude" --max-publishers 2 \
            --max-subscribers 8 --buffer 128 --history 1 >"$OUT/provide-pc$i.log" 2>&1 &
        PIDS+=($!)
    done
    for _ in $(seq 100); do
        grep -q ready "$OUT/provide-pc1.log" && grep -q ready "$OUT/provide-pc2.log" && break
        sleep 0.1
    done
    grep -q ready "$OUT/provide-pc1.log" && grep -q ready "$OUT/provide-pc2.log" \
        || { echo "run.sh: the attitude service holders did not start" >&2; cat "$OUT"/provide-*.log >&2; exit 1; }
fi
for i in 1 2; do
    "$NETNS" exec "pc$i" "$BIN/shieldposed" --config "$OUT/shieldposed-pc$i.toml" --instance "pc$i" \
        --no-view --log warn >"$OUT/shieldposed-pc$i.log" 2>&1 &
    PID[daemon-pc$i]=$!
    PIDS+=($!)
done

# -- the peer: iceoryx2 0.10's Zenoh link tunnel, one per PC and one on the surface --------------
if [ "$RUN_PEER" = 1 ]; then
    # The surface first: the PCs' zenoh sessions are clients that fail when their router is
    # not listening yet.
    case "$PROFILE" in
    default) args=() ;;
    poll10) args=(--poll 10) ;;
    # Woken by the carrier (--reactive) when an offer changes or data arrives; --poll 1000 as a
    # safety net: an offer that arrives before the tunnel has attached its wake handle (PCs
    # connecting while the surface tunnel starts) wakes nobody, and without polling the surface
    # then never discovers the service (seen in 4 of 7 runs without it).
    *) args=(--allow "shieldpose/v1/pc?/attitude" --reactive --poll 1000) ;;
    esac
    "$NETNS" exec surface "$PEER" --zenoh-config "$OUT/zenoh-surface.json5" "${args[@]}" \
        >"$OUT/tunnel-surface.log" 2>&1 &
    PID[tunnel-surface]=$!
    PIDS+=($!)
    for _ in $(seq 100); do
        [ "$(ip netns exec "${NETNS_PREFIX:-}surface" ss -Hltn 'sport = :7447' | wc -l)" -ge 2 ] && break
        sleep 0.1
    done
    for i in 1 2; do
        case "$PROFILE" in
        default) args=() ;;
        poll10) args=(--poll 10) ;;
        # Only this PC's attitude service; woken by the daemon's event after each publish (no
        # polling delay), and by the carrier when peers change (--reactive).
        *) args=(--allow "shieldpose/v1/pc$i/attitude" --listener "shieldpose/v1/pc$i/event" --reactive) ;;
        esac
        "$NETNS" exec "pc$i" "$PEER" --zenoh-config "$OUT/zenoh-pc$i.json5" "${args[@]}" \
            >"$OUT/tunnel-pc$i.log" 2>&1 &
        PID[tunnel-pc$i]=$!
        PIDS+=($!)
    done
fi

# ================================================================================================
# BRIDGE HALF: shieldpose's direct Zenoh bridge, side by side with the tunnel, same samples.
#   pc1, pc2:  shieldpose bridge --config $OUT/bridge-pcN.toml   (reads shieldpose/v1/pcN/*,
#              every attitude: rate_hz = 0; mutual TLS as deployed, certificates from
#              security/gen-certs.sh)
#   surface:   shieldpose face --config $OUT/face.toml           (router on port 7448 beside the
#              tunnel's 7447; /api/metrics: per-PC attitude latency p50/p99/max and counters)
# bridge_start starts them (pids in PID[bridge-pcN] / PID[face]: their CPU is read over the same
# window by iox_latency --cpu); bridge_snapshot NAME saves /api/metrics as $OUT/metrics-NAME.json
# (at the window's start and end); bridge_collect writes $OUT/bridge.json as
#   {"pcs":{"pc1":{"count":..,"lost":..,"p50_us":..,"p99_us":..,"max_us":..},"pc2":{..}}}
# count and lost are differences over the window; the face's own latency percentiles cover its
# last 1-2 minutes (shieldpose_face::state::LATENCY_WINDOW_NS), i.e. the window and the warm-up.
BRIDGE_PORT=7448
bridge_available() { "$BIN/shieldpose" bridge --help >/dev/null 2>&1 && "$BIN/shieldpose" face --help >/dev/null 2>&1; }
bridge_start() {
    command -v openssl >/dev/null || { log "bridge half: openssl missing (security/gen-certs.sh)"; return 1; }
    bash "$ROOT/security/gen-certs.sh" "$OUT/tls" --surface surface --surface-san "IP:10.77.1.1,IP:10.77.2.1" \
        --pcs "pc1 pc2" >"$OUT/gen-certs.log" 2>&1 || { cat "$OUT/gen-certs.log" >&2; return 1; }
    cat >"$OUT/face.toml" <<EOF
[face]
name = "bench"
[web]
listen = "127.0.0.1:8080"
[store]
path = "$OUT/face-history.sqlite"
[zenoh]
mode = "router"
listen = ["quic/10.77.1.1:$BRIDGE_PORT", "quic/10.77.2.1:$BRIDGE_PORT"]
[zenoh.tls]
ca = "$OUT/tls/ca.pem"
cert = "$OUT/tls/surface.pem"
key = "$OUT/tls/surface.key"
[zenoh.access]
commanders = []
pcs = ["pc1", "pc2"]
EOF
    "$NETNS" exec surface "$BIN/shieldpose" face --config "$OUT/face.toml" --log warn >"$OUT/face.log" 2>&1 &
    PID[face]=$!
    PIDS+=($!)
    for _ in $(seq 100); do
        [ "$(ip netns exec "${NETNS_PREFIX:-}surface" ss -Hlun "sport = :$BRIDGE_PORT" | wc -l)" -ge 2 ] && break
        sleep 0.1
    done
    for i in 1 2; do
        cat >"$OUT/bridge-pc$i.toml" <<EOF
[bridge]
face = "bench"
pc = "pc$i"
[ipc]
instance = "pc$i"
[attitude]
rate_hz = 0.0
[zenoh]
mode = "client"
connect = ["quic/10.77.$i.1:$BRIDGE_PORT"]
[zenoh.tls]
ca = "$OUT/tls/ca.pem"
cert = "$OUT/tls/pc$i.pem"
key = "$OUT/tls/pc$i.key"
EOF
        "$NETNS" exec "pc$i" "$BIN/shieldpose" bridge --config "$OUT/bridge-pc$i.toml" --log warn \
            >"$OUT/bridge-pc$i.log" 2>&1 &
        PID[bridge-pc$i]=$!
        PIDS+=($!)
    done
}
bridge_snapshot() {
    "$NETNS" exec surface curl -sf --max-time 5 http://127.0.0.1:8080/api/metrics >"$OUT/metrics-$1.json"
}
bridge_collect() {
    python3 - "$OUT" <<'PY'
import json, os, sys
out = sys.argv[1]
a = {p["pc"]: p for p in json.load(open(os.path.join(out, "metrics-start.json")))["pcs"]}
b = {p["pc"]: p for p in json.load(open(os.path.join(out, "metrics-end.json")))["pcs"]}
pcs = {}
for pc, e in sorted(b.items()):
    s = a.get(pc, {"streams": {"attitude": {"received": 0, "lost": 0}}})
    ea, sa, lat = e["streams"]["attitude"], s["streams"]["attitude"], e["latency_us"]
    pcs[pc] = {"count": ea["received"] - sa["received"], "lost": ea["lost"] - sa["lost"],
               "p50_us": lat["p50_us"], "p99_us": lat["p99_us"], "max_us": lat["max_us"],
               "latency_samples": lat["samples"], "online": e["online"]}
json.dump({"pcs": pcs}, open(os.path.join(out, "bridge.json"), "w"), indent=1)
PY
}
BRIDGE_RAN=0
if [ "$RUN_BRIDGE" = 1 ]; then
    if bridge_available && bridge_start; then
        BRIDGE_RAN=1
    else
        log "bridge half: shieldpose bridge/face not available yet (bench/face/run.sh hook), peer only"
    fi
fi
# ================================================================================================

# -- measure -------------------------------------------------------------------------------------
cpu_args=()
for k in "${!PID[@]}"; do cpu_args+=(--cpu "$k=${PID[$k]}"); done
svc_args=()
if [ "$RUN_PEER" = 1 ]; then
    svc_args=(--service shieldpose/v1/pc1/attitude --service shieldpose/v1/pc2/attitude)
else
    # Nothing carries the attitudes to the surface's iceoryx2: time the window on the daemons'
    # own service in pc1 (CPU figures only).
    svc_args=(--service shieldpose/v1/pc1/attitude)
fi
rx_ns=surface
[ "$RUN_PEER" = 1 ] || rx_ns=pc1
log "measuring for $SECONDS_WINDOW s (waiting up to 90 s for the services to reach the surface)"
"$NETNS" exec "$rx_ns" "$IOX_LATENCY" "${svc_args[@]}" --seconds "$SECONDS_WINDOW" --wait 90 \
    --poll-us "${RX_POLL_US:-200}" --series "$OUT/peer-series.csv" "${cpu_args[@]}" \
    >"$OUT/peer.json" 2>"$OUT/iox_latency.log" &
RX=$!
if [ "$BRIDGE_RAN" = 1 ]; then
    # The window starts when iox_latency says so: the bridge's counters are taken then too.
    while kill -0 "$RX" 2>/dev/null && ! grep -qs measuring "$OUT/iox_latency.log"; do sleep 0.05; done
    bridge_snapshot start || log "bridge half: /api/metrics at the window's start failed"
fi
if ! wait "$RX"; then
    log "iox_latency failed:"; cat "$OUT/iox_latency.log" >&2
    for f in "$OUT"/tunnel-*.log; do [ -f "$f" ] && { echo "== $f" >&2; tail -20 "$f" >&2; }; done
    exit 1
fi
if [ "$RUN_PEER" = 1 ]; then
    # What the tunnel created on the surface (the static service configs), for the record.
    mkdir -p "$OUT/surface-services"
    cp "$("$NETNS" root surface)"/tmp/iceoryx2/services/*.service "$OUT/surface-services/" 2>/dev/null || true
fi
if [ "$BRIDGE_RAN" = 1 ]; then
    { bridge_snapshot end && bridge_collect; } || log "bridge half: collecting /api/metrics failed"
fi
LOAD_END=$(cut -d' ' -f1-3 /proc/loadavg)

# -- report --------------------------------------------------------------------------------------
python3 - "$OUT" "$PROFILE" "$RUN_PEER" "$LOAD_START" "$LOAD_END" <<'PY'
import json, os, sys
out, profile, run_peer, load0, load1 = sys.argv[1:6]
peer = json.load(open(os.path.join(out, "peer.json")))
bridge = None
p = os.path.join(out, "bridge.json")
if os.path.exists(p):
    bridge = json.load(open(p))
cpu = peer.get("cpu_pct", {})
rows = []
def ms(v):
    return "-" if v is None else f"{v / 1000:.2f}"
if run_peer == "1":
    for s in peer["services"]:
        pc = s["service"].split("/")[2]
        rows.append(("peer (iox2 tunnel)", pc, s["count"], s["lost"], ms(s["p50_us"]), ms(s["p99_us"]),
                     ms(s["max_us"]), cpu.get(f"tunnel-{pc}"), cpu.get("tunnel-surface")))
if bridge:
    for pc, s in sorted(bridge.get("pcs", {}).items()):
        rows.append(("shieldpose bridge", pc, s.get("count"), s.get("lost"), ms(s.get("p50_us")),
                     ms(s.get("p99_us")), ms(s.get("max_us")), cpu.get(f"bridge-{pc}"), cpu.get("face")))
hdr = ("carrier", "pc", "samples", "lost", "p50 ms", "p99 ms", "max ms", "CPU% pc side", "CPU% surface")
w = [max(len(str(x)) for x in col) for col in zip(hdr, *rows)] if rows else [len(h) for h in hdr]
fmt = "  ".join("{:<%d}" % n for n in w)
print()
print(f"face benchmark, profile {profile}, window {peer['window_s']} s, load average {load0} (start) / {load1} (end)")
print(fmt.format(*hdr))
for r in rows:
    print(fmt.format(*["-" if x is None else x for x in r]))
print("CPU % of one core over the window: " + ", ".join(f"{k} {v}" for k, v in sorted(cpu.items())))
if not bridge:
    print("bridge half: not run (bench/face/run.sh BRIDGE HALF hook)")
res = {"profile": profile, "load_start": load0, "load_end": load1, "peer": peer if run_peer == "1" else None,
       "bridge": bridge, "cpu_pct": cpu, "out": out}
json.dump(res, open(os.path.join(out, "results.json"), "w"), indent=1)
json.dump(res, open(os.path.join(os.path.dirname(out), "results-latest.json"), "w"), indent=1)
PY
log "results in $OUT"
