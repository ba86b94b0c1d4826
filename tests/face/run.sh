#!/usr/bin/env bash
# End-to-end test of the face across real network boundaries: two support PCs and the surface
# as network namespaces (tests/face/netns.sh), each PC with its own /dev/shm and /tmp, daemons
# replaying generated candump logs, bridges over Zenoh (QUIC, mutual TLS) to the surface's face
# service, and Debian's headless Chromium (playwright-core) reading the surface page inside the
# surface namespace; then pc2's link is cut silently (nftables drops every packet on both ends)
# and restored, and last the surface's face process is killed and started again. See
# tests/face/README.md.
#
# Usage: bash tests/face/run.sh [--no-build] [--keep-out]
#   --no-build  do not run cargo build; use target/release/shieldposed and shieldpose as they are
# Environment: NETNS_PREFIX (default "face-": namespaces face-pc1, face-pc2, face-surface, so a
# benchmark on the plain names can run beside it), FACE_HOLD_S (hold part of the logs, default
# 150 s), CARGO_TARGET_DIR.
# Exit status: 0 every check passed, 1 a check failed, 2 setup error. Artefacts: tests/face/out/.
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO=$(cd "$HERE/../.." && pwd)
OUT=$HERE/out
export NETNS_PREFIX=${NETNS_PREFIX:-face-}
NETNS_SH=$HERE/netns.sh
NETNS=(bash "$NETNS_SH")
BIN=${CARGO_TARGET_DIR:-$REPO/target}/release
HOLD_S=${FACE_HOLD_S:-150}
RAMP_S=3
# The page's detection limit: a killed bridge shows offline within this many seconds.
LIMIT_S=3
# A cut cable (a silent link, no FIN/RST): the surface's Zenoh link lease (lease_ms = 1000, 4
# keep-alives per lease) must show the PC offline within the same limit, never loosened.
CUT_PC=pc2
CUT_LIMIT_S=$LIMIT_S
# The link stays silent this long from the cut: well past the lease on both ends, so that the
# bridge's own Zenoh client has dropped the session too and its reconnect attempts (QUIC
# handshakes) vanish into the silence; the restore meets one of them under way.
CUT_HOLD_S=6
# Link back: the bridge's Zenoh client reconnects by itself (retry period 0.5 s doubling up to
# 4 s, bridge/src/zconf.rs); the PC must be online with fresh attitudes within this.
RECONNECT_LIMIT_S=15
# The surface's face process killed and started again: both PCs online with fresh attitudes
# within this (the lease, the router's start, the bridges' retry period).
RESTART_LIMIT_S=15

NO_BUILD=0
while (($#)); do
    case $1 in
        --no-build) NO_BUILD=1 ;;
        -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) echo "face: unknown option $1" >&2; exit 2 ;;
    esac
    shift
done

T_START=$EPOCHREALTIME
now_ms() { local t=$EPOCHREALTIME; echo "${t%.*}${t#*.}" | cut -c1-13; }
since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }
say() { printf 'face: %s\n' "$*"; }
die() { printf 'face: error: %s\n' "$*" >&2; exit 2; }

PASSED=0
FAILED=0
SUMMARY=0
# result PASS|FAIL NAME DETAIL
result() {
    case $1 in
        PASS) PASSED=$((PASSED + 1)) ;;
        FAIL) FAILED=$((FAILED + 1)) ;;
    esac
    printf '%s %s %s\n' "$1" "$2" "${*:3}"
    printf '%s %s %s\n' "$1" "$2" "${*:3}" >>"$OUT/results.txt"
}
# count_results FILE: add the PASS/FAIL lines another program printed.
count_results() {
    local p f
    p=$(grep -c '^PASS ' "$1" || true)
    f=$(grep -c '^FAIL ' "$1" || true)
    PASSED=$((PASSED + p))
    FAILED=$((FAILED + f))
    grep -E '^(PASS|FAIL) ' "$1" >>"$OUT/results.txt" || true
}

declare -A PIDS=()
BR_PID=""
# start NAME NS CMD..: CMD in namespace NS, output to out/logs/NAME.log (appended: restarts).
start() {
    local name=$1 ns=$2
    shift 2
    printf '==== %s: %s\n' "$(date -u +%FT%T.%3NZ)" "$*" >>"$OUT/logs/$name.log"
    (
        # Not the browser's pipes (a bridge restarted during the browser run would hold them).
        if [[ -n $BR_PID ]]; then exec {BR_OUT}<&- {BR_IN}>&-; fi
        exec "${NETNS[@]}" exec "$ns" "$@"
    ) >>"$OUT/logs/$name.log" 2>&1 &
    PIDS[$name]=$!
}
# stop NAME [SIGNAL]: signal (default TERM) NAME, wait for it (KILL after 5 s).
stop() {
    local pid=${PIDS[$1]:-} sig=${2:-TERM}
    [[ -n $pid ]] || return 0
    kill -"$sig" "$pid" 2>/dev/null || true
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
    unset "PIDS[$1]"
}
# The cut: an nftables netdev table whose ingress chain drops (and counts) every packet that
# arrives on the PC's veth, at both ends (surface: sp-<pc>, PC: sp-surf; tests/face/netns.sh).
# Senders' transmissions succeed and vanish, as on a cut cable: no FIN, no RST, no ICMP, no
# carrier change (`ip link set down` would error or reset the sockets at once). (tc netem would
# do the same; this kernel has no sch_netem.)
CUT_TABLE=shieldpose_face_cut
CUT_ON=""
# cut_ends PC: "NAMESPACE:DEVICE" for both ends of PC's link.
cut_ends() { echo "${NETNS_PREFIX}surface:sp-$1 ${NETNS_PREFIX}$1:sp-surf"; }
# cut_link PC: make PC's link silent.
cut_link() {
    local e
    CUT_ON=$1
    for e in $(cut_ends "$1"); do
        printf 'table netdev %s {\n\tchain ingress {\n\t\ttype filter hook ingress device "%s" priority -500; policy accept;\n\t\tcounter drop\n\t}\n}\n' \
            "$CUT_TABLE" "${e#*:}" | ip netns exec "${e%%:*}" nft -f - || return 1
    done
}
# cut_dropped PC: "<surface end> <PC end>" packets dropped so far.
cut_dropped() {
    local e n out=()
    for e in $(cut_ends "$1"); do
        n=$(ip netns exec "${e%%:*}" nft list table netdev "$CUT_TABLE" 2>/dev/null |
            sed -n 's/.*counter packets \([0-9]*\) .*/\1/p')
        out+=("${n:-?}")
    done
    echo "${out[*]}"
}
# restore_link PC: remove the cut (idempotent: also the trap's, after a failure).
restore_link() {
    local e rc=0
    for e in $(cut_ends "$1"); do
        if ip netns exec "${e%%:*}" nft list table netdev "$CUT_TABLE" >/dev/null 2>&1; then
            ip netns exec "${e%%:*}" nft delete table netdev "$CUT_TABLE" || rc=1
        fi
    done
    ((rc)) || CUT_ON=""
    return "$rc"
}
cleanup() {
    local rc=$? n
    trap - EXIT INT TERM
    if [[ -n $BR_PID ]]; then kill -TERM "$BR_PID" 2>/dev/null || true; fi
    if [[ -n $CUT_ON ]]; then
        n=$CUT_ON
        if restore_link "$n" 2>/dev/null; then
            printf 'face: cleanup: removed the cut of %s'"'"'s link\n' "$n" >&2
        else
            printf 'face: cleanup: could not remove the cut of %s'"'"'s link (netns.sh down removes it with the namespaces)\n' "$n" >&2
        fi
    fi
    for n in "${!PIDS[@]}"; do stop "$n"; done
    "${NETNS[@]}" down >/dev/null 2>&1 || true
    if ((!SUMMARY)); then
        printf 'face: stopped before the end (exit %d)\n' "$rc" >&2
        printf '%d passed, %d failed\n' "$PASSED" "$((FAILED + 1))"
        rc=$((rc ? rc : 1))
    fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# ---- set-up ------------------------------------------------------------------------------
((EUID == 0)) || die "needs root (network and mount namespaces)"
for t in ip unshare mount python3 node; do command -v "$t" >/dev/null || die "$t not found"; done
command -v nft >/dev/null || die "nft not found (apt-get install nftables: the cut-cable step)"
[[ -x /usr/bin/chromium ]] || die "/usr/bin/chromium not found (apt-get install chromium)"
rm -rf "$OUT"
mkdir -p "$OUT/logs"
: >"$OUT/results.txt"

if ((!NO_BUILD)); then
    say "cargo build --release -p shieldposed -p shieldpose-tools"
    (cd "$REPO" && cargo build --release -p shieldposed -p shieldpose-tools) || die "cargo build failed"
fi
for b in shieldposed shieldpose; do [[ -x $BIN/$b ]] || die "$BIN/$b missing (cargo build --release -p shieldposed -p shieldpose-tools)"; done
SP=$BIN/shieldpose
# The real bridge and surface service are required: without them this test has nothing to test.
for c in bridge face; do
    "$SP" "$c" --help >/dev/null 2>&1 ||
        die "'$SP $c --help' failed: this shieldpose has no working '$c' command (cargo build --release -p shieldpose-tools)"
done

if [[ ! -d $HERE/browser/node_modules/playwright-core ]]; then
    say "npm ci in tests/face/browser"
    (cd "$HERE/browser" && npm ci --no-audit --no-fund --loglevel=error) >"$OUT/logs/npm-ci.log" 2>&1 ||
        { tail -n 20 "$OUT/logs/npm-ci.log" >&2; die "npm ci failed"; }
fi

T_GEN=$EPOCHREALTIME
python3 "$HERE/gen_logs.py" --shieldpose "$SP" --out "$OUT/logs" --pc pc1=1-12 --pc pc2=13-24 \
    --ramp "$RAMP_S" --hold "$HOLD_S" | sed 's/^/face: /'
say "candump logs generated in $(since "$T_GEN") s"

"${NETNS[@]}" up || die "netns.sh up failed"
say "namespaces ${NETNS_PREFIX}pc1 ${NETNS_PREFIX}pc2 ${NETNS_PREFIX}surface up"

# ---- support PCs: configs, alarm service ---------------------------------------------------
declare -A SUPPORTS=([pc1]=1-12 [pc2]=13-24)
for pc in pc1 pc2; do
    mkdir -p "$OUT/$pc"
    cat >"$OUT/$pc/shieldposed.toml" <<EOF
# Generated by tests/face/run.sh: $pc replays its generated candump log.
[face]
supports = "${SUPPORTS[$pc]}"

[source]
kind = "candump"
path = "$OUT/logs/$pc.log"
pace = "recorded"
loop = false
EOF
    start "$pc-alarm" "$pc" "$SP" alarm
done

# ---- the surface and the bridges ---------------------------------------------------------
FACE_NAME=panel1
WEB=10.77.1.1:8080
# start_bridge PC: the PC's bridge in its namespace (appends to out/logs/PC-bridge.log).
start_bridge() { start "$1-bridge" "$1" "$SP" bridge --config "$OUT/$1/bridge.toml"; }
command -v openssl >/dev/null || die "openssl not found (security/gen-certs.sh needs it)"
# Certificates at test time: the face's CA, the surface (SANs: the addresses the bridges
# connect to) and one per PC.
bash "$REPO/security/gen-certs.sh" "$OUT/certs" --surface surface \
    --surface-san "IP:10.77.1.1,IP:10.77.2.1" --pcs "pc1 pc2" >"$OUT/logs/gen-certs.log" 2>&1 ||
    { cat "$OUT/logs/gen-certs.log" >&2; die "security/gen-certs.sh failed"; }
mkdir -p "$OUT/surface"
python3 "$HERE/toml_set.py" "$REPO/config/examples/surface.toml" "$OUT/surface/surface.toml" \
    "face.name=\"$FACE_NAME\"" "web.listen=\"$WEB\"" \
    "store.path=\"$OUT/surface/face-history.sqlite\"" \
    'zenoh.listen=["quic/10.77.1.1:7447", "quic/10.77.2.1:7447"]' \
    "zenoh.tls.ca=\"$OUT/certs/ca.pem\"" "zenoh.tls.cert=\"$OUT/certs/surface.pem\"" \
    "zenoh.tls.key=\"$OUT/certs/surface.key\"" \
    'zenoh.access.pcs=["pc1", "pc2"]' 'zenoh.access.commanders=["surface"]' || die "surface.toml"
i=0
for pc in pc1 pc2; do
    i=$((i + 1))
    python3 "$HERE/toml_set.py" "$REPO/config/examples/bridge.toml" "$OUT/$pc/bridge.toml" \
        "bridge.face=\"$FACE_NAME\"" "bridge.pc=\"$pc\"" "zenoh.connect=[\"quic/10.77.$i.1:7447\"]" \
        "zenoh.tls.ca=\"$OUT/certs/ca.pem\"" "zenoh.tls.cert=\"$OUT/certs/$pc.pem\"" \
        "zenoh.tls.key=\"$OUT/certs/$pc.key\"" || die "$pc bridge.toml"
done
start surface-face surface "$SP" face --config "$OUT/surface/surface.toml"
up=0
for _ in $(seq 100); do
    if "${NETNS[@]}" exec surface python3 -c "import urllib.request as u; u.urlopen('http://$WEB/api/pcs', timeout=1)" 2>/dev/null; then up=1; break; fi
    kill -0 "${PIDS[surface-face]}" 2>/dev/null || break
    sleep 0.1
done
((up)) || { tail -n 30 "$OUT/logs/surface-face.log" >&2; die "shieldpose face did not serve http://$WEB/ (out/logs/surface-face.log)"; }
say "shieldpose face serving http://$WEB/ in the surface namespace, Zenoh router on quic/10.77.1.1:7447 and quic/10.77.2.1:7447"
for pc in pc1 pc2; do start_bridge "$pc"; done
say "shieldpose bridge started in pc1 and pc2 (they wait for shieldposed)"

# ---- the daemons: last, so that the bridges see every sample and alarm record from the start --
T_DAEMONS=$EPOCHREALTIME
for pc in pc1 pc2; do
    start "$pc-shieldposed" "$pc" "$BIN/shieldposed" --config "$OUT/$pc/shieldposed.toml" --no-view
done
say "shieldposed started in pc1 and pc2 (shieldpose alarm beside each)"

# ---- isolation: nothing of the PCs' iceoryx2 is visible outside them ------------------------
if "${NETNS[@]}" exec surface "$SP" status --once --timeout 1 >"$OUT/logs/surface-status.log" 2>&1; then
    result FAIL isolation "shieldpose status in the surface namespace saw a daemon (iceoryx2 not isolated)"
else
    result PASS isolation "no daemon visible from the surface namespace's /dev/shm and /tmp"
fi

# ---- what the daemons published ----------------------------------------------------------
# After the ramp: 2 s of every 10th sample, read inside each PC namespace from its iceoryx2.
wait_until=$(awk -v a="$T_DAEMONS" -v r="$RAMP_S" 'BEGIN { printf "%.3f", a + r + 1.5 }')
while awk -v w="$wait_until" -v n="$EPOCHREALTIME" 'BEGIN { exit !(n < w) }'; do sleep 0.1; done
for pc in pc1 pc2; do
    start "$pc-log" "$pc" timeout -s INT 2 "$SP" log --format jsonl --every 10 --out "$OUT/$pc/published"
done
for pc in pc1 pc2; do
    pid=${PIDS[$pc-log]}
    wait "$pid" || true
    unset "PIDS[$pc-log]"
done
python3 "$HERE/published.py" --targets "$OUT/logs/targets.json" \
    --pc "pc1=$OUT/pc1/published:$OUT/logs/pc1-alarm.log" \
    --pc "pc2=$OUT/pc2/published:$OUT/logs/pc2-alarm.log" \
    --out "$OUT/published.json" >"$OUT/published.txt" || true
cat "$OUT/published.txt"
count_results "$OUT/published.txt"
[[ -s $OUT/published.json ]] || die "no published values"

# ---- the browser in the surface namespace ----------------------------------------------------
URL=http://$WEB
BROWSER_ARGS=(--expect "$OUT/published.json" --out "$OUT" --limit-s "$LIMIT_S" --url "$URL"
    --offline-pc pc1 --support-page pc1/7 --support-page pc2/18)

say "headless chromium in the surface namespace: $URL"
coproc BROWSER { exec "${NETNS[@]}" exec surface node "$HERE/browser/check.mjs" "${BROWSER_ARGS[@]}" 2>>"$OUT/logs/browser.stderr"; }
# Copies of the coprocess's pid and pipes: bash drops its own as soon as the coprocess ends.
BR_PID=$BROWSER_PID
exec {BR_OUT}<&"${BROWSER[0]}" {BR_IN}>&"${BROWSER[1]}"
: >"$OUT/browser.txt"
while IFS= read -r line <&"$BR_OUT"; do
    printf '%s\n' "$line" >>"$OUT/browser.txt"
    case $line in
        "@@ KILL "*)
            pc=${line#@@ KILL }
            t=$(now_ms)
            stop "$pc-bridge" KILL
            say "killed $pc's bridge (SIGKILL)"
            printf 'done %s\n' "$t" >&"$BR_IN"
            ;;
        "@@ RESTART "*)
            pc=${line#@@ RESTART }
            t=$(now_ms)
            start_bridge "$pc"
            say "restarted $pc's bridge"
            printf 'done %s\n' "$t" >&"$BR_IN"
            ;;
        *) printf '%s\n' "$line" ;;
    esac
done
BR_RC=0
wait "$BR_PID" || BR_RC=$?
BR_PID=""
exec {BR_OUT}<&- {BR_IN}>&-
count_results "$OUT/browser.txt"
((BR_RC == 0 || BR_RC == 1)) || result FAIL browser "check.mjs exited $BR_RC (see out/logs/browser.stderr)"

# ---- unauthenticated peer ----------------------------------------------------------------
# `shieldpose face-probe` connects to the surface's router like any peer on a PC's network,
# subscribes to shieldpose/<face>/** and (--send-target) puts a target for pc2's support 13.
# Refused for reading: no connection, or not one sample. Refused for commanding: pc2's bridge,
# which logs every target that reaches it (handed on or refused), sees none. Positive controls
# with the surface's (commanding) identity show that both paths work when permitted.
# probe NAME NS ARGS..: out/logs/probe-NAME.json (the probe's JSON line) and .stderr.
probe() {
    local name=$1 ns=$2
    shift 2
    timeout 30 "${NETNS[@]}" exec "$ns" "$SP" face-probe --face "$FACE_NAME" "$@" \
        >"$OUT/logs/probe-$name.json" 2>"$OUT/logs/probe-$name.stderr" || true
}
# probe_summary NAME: "connected=<bool> samples=<n> keys=<k1,k2,..>" from the probe's JSON.
probe_summary() { python3 "$HERE/probe_summary.py" "$OUT/logs/probe-$1.json"; }
# targets_at PC: targets that reached PC's bridge so far (handed on or refused).
targets_at() { sed 's/\x1b\[[0-9;]*m//g' "$OUT/logs/$1-bridge.log" | grep -cE 'target from the surface handed|target refused' || true; }

CERTS=$OUT/certs
n0=$(targets_at pc2)
probe nocert pc2 --connect quic/10.77.2.1:7447 --ca "$CERTS/ca.pem" --seconds 2 --send-target pc2:13:2300
sum=$(probe_summary nocert)
if [[ $sum == connected=false* || $sum == *" samples=0 "* ]]; then
    result PASS unauthenticated-read "no client certificate, from pc2's network: $sum"
else
    result FAIL unauthenticated-read "no client certificate, from pc2's network: $sum"
fi
# A genuine PC certificate may publish its own streams only: pc1 reading pc2, commanding pc2
# (two probes: a probe's own put comes back to its own subscriber locally).
probe pc1-read pc1 --connect quic/10.77.1.1:7447 --ca "$CERTS/ca.pem" --cert "$CERTS/pc1.pem" \
    --key "$CERTS/pc1.key" --seconds 2
probe pc1-command pc1 --connect quic/10.77.1.1:7447 --ca "$CERTS/ca.pem" --cert "$CERTS/pc1.pem" \
    --key "$CERTS/pc1.key" --seconds 0.5 --send-target pc2:13:2300
sum=$(probe_summary pc1-read)
if [[ $sum == connected=true* && $sum != *"/pc2/"* ]]; then
    result PASS pc-cross-read "pc1's certificate sees nothing of pc2: $sum"
else
    result FAIL pc-cross-read "pc1's certificate received pc2's data: $sum"
fi
sleep 1
n1=$(targets_at pc2)
if ((n1 == n0)); then
    result PASS unauthenticated-command "no target reached pc2's bridge from the peer without certificate nor from pc1's certificate"
else
    result FAIL unauthenticated-command "$((n1 - n0)) target(s) reached pc2's bridge from a peer not allowed to command (out/logs/pc2-bridge.log)"
fi
# Positive controls: the surface identity reads the whole face and its target arrives.
probe surface pc2 --connect quic/10.77.2.1:7447 --ca "$CERTS/ca.pem" --cert "$CERTS/surface.pem" \
    --key "$CERTS/surface.key" --seconds 2
sum=$(probe_summary surface)
if [[ $sum == *"panel1/pc1/attitude"* && $sum == *"panel1/pc2/attitude"* ]]; then
    result PASS commander-read "control: the surface's certificate reads both PCs: $sum"
else
    result FAIL commander-read "control: the surface's certificate should read both PCs: $sum"
fi
"${NETNS[@]}" exec surface "$SP" face-target --config "$OUT/surface/surface.toml" --pc pc2 --support 13 \
    --height 2300 >"$OUT/logs/face-target.log" 2>&1 || true
for _ in $(seq 30); do (($(targets_at pc2) > n1)) && break; sleep 0.1; done
n2=$(targets_at pc2)
if ((n2 == n1 + 1)); then
    result PASS commander-command "control: shieldpose face-target (surface certificate) reached pc2's bridge"
else
    result FAIL commander-command "control: the surface's target should reach pc2's bridge once, got $((n2 - n1)) (out/logs/face-target.log)"
fi

# ---- cut cable: pc2's link goes silent, then comes back ------------------------------------
# No FIN, no RST: only the Zenoh link lease can tell the surface (it marks the PC offline when
# the lease expires and the PC's liveliness token goes with the session). pc2's bridge is left
# alone: once the link is back its Zenoh client must reconnect by itself.
# linkcut PHASE SINCE LIMIT MAX [ARG..]: tests/face/linkcut.py in the surface namespace.
linkcut() {
    local phase=$1 since=$2 limit=$3 max=$4
    shift 4
    "${NETNS[@]}" exec surface python3 "$HERE/linkcut.py" --url "$URL" --phase "$phase" \
        --pc "$CUT_PC" --others pc1 --since "$since" --limit "$limit" --max "$max" \
        --trace "$OUT/logs/linkcut-trace.jsonl" "$@" >"$OUT/linkcut-$phase.txt" 2>>"$OUT/logs/linkcut.stderr" || true
    grep -v '^TIMING ' "$OUT/linkcut-$phase.txt" || true
    grep '^TIMING ' "$OUT/linkcut-$phase.txt" | sed 's/^/face: /' || true
    count_results "$OUT/linkcut-$phase.txt"
}
CUT_BRIDGE=${PIDS[$CUT_PC-bridge]:-none}
T_CUT=$EPOCHREALTIME
if cut_link "$CUT_PC"; then
    say "$CUT_PC's link cut: nftables drops every packet arriving on the surface's sp-$CUT_PC and $CUT_PC's sp-surf"
    linkcut cut "$T_CUT" "$CUT_LIMIT_S" "$((CUT_LIMIT_S + 7 > CUT_HOLD_S ? CUT_LIMIT_S + 7 : CUT_HOLD_S))" --hold "$CUT_HOLD_S"
    ip netns exec "${NETNS_PREFIX}$CUT_PC" ss -tuanoi >"$OUT/logs/cut-ss-$CUT_PC.txt" 2>&1 || true
    ip netns exec "${NETNS_PREFIX}surface" ss -tuanoi >"$OUT/logs/cut-ss-surface.txt" 2>&1 || true
    dropped=$(cut_dropped "$CUT_PC")
    T_RESTORE=$EPOCHREALTIME
    if restore_link "$CUT_PC"; then
        say "$CUT_PC's link restored after $(awk -v a="$T_CUT" -v b="$T_RESTORE" 'BEGIN { printf "%.2f", b - a }') s of silence"
        read -r d_surf d_pc <<<"$dropped"
        if [[ $d_surf =~ ^[0-9]+$ && $d_pc =~ ^[0-9]+$ ]] && ((d_surf > 0 && d_pc > 0)) &&
            kill -0 "$CUT_BRIDGE" 2>/dev/null; then
            result PASS cut-silent "packets dropped during the cut: $d_surf arriving at the surface, $d_pc arriving at $CUT_PC (dropped on arrival: every send succeeded, nothing was refused or reset); $CUT_PC's bridge (pid $CUT_BRIDGE) ran throughout"
        else
            result FAIL cut-silent "packets dropped during the cut: surface '$d_surf', $CUT_PC '$d_pc' (both must be > 0); bridge pid $CUT_BRIDGE $(kill -0 "$CUT_BRIDGE" 2>/dev/null && echo running || echo gone)"
        fi
        linkcut restore "$T_RESTORE" "$RECONNECT_LIMIT_S" 30 --expect "$OUT/published.json"
        if kill -0 "$CUT_BRIDGE" 2>/dev/null; then
            say "$CUT_PC's bridge (pid $CUT_BRIDGE) still the one started at the beginning"
        else
            result FAIL cut-bridge "$CUT_PC's bridge (pid $CUT_BRIDGE) is gone (out/logs/$CUT_PC-bridge.log)"
        fi
    else
        result FAIL cut-restore "could not remove the nftables table $CUT_TABLE"
    fi
else
    result FAIL cut "could not install the nftables drop at both ends of $CUT_PC's link"
    restore_link "$CUT_PC" || true
fi

# ---- surface restart: the face process dies and comes back ---------------------------------
# SIGKILL, as a crash or a power loss of the surface: no session is closed, so each bridge's
# Zenoh client learns of it by itself (at the latest from the link lease: QUIC sends nothing for
# a dead process) and reconnects once the new router listens. The bridges are left alone.
FACE_BRIDGES="${PIDS[pc1-bridge]:-none} ${PIDS[pc2-bridge]:-none}"
T_FACE_KILL=$EPOCHREALTIME
stop surface-face KILL
start surface-face surface "$SP" face --config "$OUT/surface/surface.toml"
say "killed the surface's face process (SIGKILL) and started it again; the bridges left alone"
"${NETNS[@]}" exec surface python3 "$HERE/restart.py" --url "$URL" --pcs pc1,pc2 --since "$T_FACE_KILL" \
    --limit "$RESTART_LIMIT_S" --max 30 --expect "$OUT/published.json" >"$OUT/restart.txt" \
    2>>"$OUT/logs/restart.stderr" || true
grep -v '^TIMING ' "$OUT/restart.txt" || true
grep '^TIMING ' "$OUT/restart.txt" | sed 's/^/face: /' || true
count_results "$OUT/restart.txt"
[[ "${PIDS[pc1-bridge]:-none} ${PIDS[pc2-bridge]:-none}" == "$FACE_BRIDGES" ]] &&
    kill -0 ${FACE_BRIDGES} 2>/dev/null ||
    result FAIL surface-restart-bridges "the bridges ($FACE_BRIDGES) should run throughout the surface's restart"

# ---- end ---------------------------------------------------------------------------------
for n in "${!PIDS[@]}"; do stop "$n"; done
"${NETNS[@]}" down
say "whole run $(since "$T_START") s; artefacts in $OUT (face.png, logs/, results.txt)"
SUMMARY=1
printf '%d passed, %d failed\n' "$PASSED" "$FAILED"
((FAILED == 0)) || exit 1
