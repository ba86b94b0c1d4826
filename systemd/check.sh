#!/usr/bin/env bash
# Offline checks of systemd/: needs systemd-analyze (252 here) and python3, not a
# running systemd, and touches nothing outside a temporary directory.
#
#   1. install.sh --root TMP with stub binaries, for a support PC (twice: the second
#      run must change nothing), and a --dry-run that must leave TMP as it was; the
#      same for --role surface in a second root, then both roles in one root;
#   2. systemd-analyze verify on every unit as installed (with the can0 and TLS key
#      drop-ins): any diagnostic at all fails, since verify exits 0 on unknown keys;
#   3. systemd-analyze security --offline=true on every unit: prints the exposure
#      and fails above the recorded maximum (README.md, "Exposure");
#   4. every key of iceoryx2.toml is one iceoryx2 0.10 knows (it ignores unknown keys);
#   5. every Section.Key of network/*.network|*.netdev is in this systemd-networkd's
#      table (and of *.link in systemd-udevd's, when udevd is installed).
#
# Exit 0 when all pass, 1 when a check fails, 2 when a tool is missing.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/.." && pwd)

# Exposure maxima (systemd-analyze 252, --offline=true), measured when the units
# were written; a hardening regression fails the check. Lower them when a unit
# gets tighter.
declare -A max_exposure=(
    [shieldposed.service]=1.5
    [shieldpose-log.service]=0.6
    [shieldpose-alarm.service]=0.6
    [shieldpose-control.service]=1.4
    [shieldpose-bridge.service]=1.3
    [shieldpose-face.service]=1.0
)
# A support PC's units (install.sh), and the surface host's (install.sh --role surface).
units=(shieldposed.service shieldpose-log.service shieldpose-alarm.service
    shieldpose-control.service shieldpose-bridge.service shieldpose.target)
surface_units=(shieldpose-face.service shieldpose-surface.target)
# The bridge's TLS key as bridge.toml must name it: the credential of its drop-in.
cred_key=/run/credentials/shieldpose-bridge.service/pc.key

for tool in systemd-analyze python3; do
    command -v "$tool" >/dev/null || { echo "check.sh: $tool not found" >&2; exit 2; }
done

failed=0
fail() { echo "FAIL: $*"; failed=1; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
root=$tmp/root
surface=$tmp/surface
mkdir -p "$root/usr/lib/systemd" "$surface/usr/lib/systemd" "$tmp/bin"

# The targets and services our units refer to (sysinit.target, multi-user.target,
# systemd-networkd-wait-online@.service, ...) are looked up inside --root: give the
# staging root a copy of the host's vendor units.
host_units=
for dir in /usr/lib/systemd/system /lib/systemd/system; do
    if [ -d "$dir" ]; then host_units=$dir; break; fi
done
[ -n "$host_units" ] || { echo "check.sh: no systemd unit directory on this host" >&2; exit 2; }
cp -a "$host_units" "$root/usr/lib/systemd/system"
cp -a "$host_units" "$surface/usr/lib/systemd/system"

# Stub binaries at the ExecStart paths (verify checks that they are executable).
for bin in shieldposed shieldpose; do
    printf '#!/bin/sh\nexit 0\n' >"$tmp/bin/$bin"
    chmod 0755 "$tmp/bin/$bin"
done

echo "== install.sh --root (staging root, stub binaries)"
failed_before=$failed
# The first run names no PC (the bridge's name comes from the example: pc1), the
# next ones --pc pc1: the same result, so the third run must change nothing.
install_args=(--root "$root" --bin-dir "$tmp/bin" --enable --can-if can0)
"$here/install.sh" "${install_args[@]}" --network can0 >"$tmp/install1.log" 2>&1 \
    || { cat "$tmp/install1.log"; fail "install.sh --root"; }
"$here/install.sh" "${install_args[@]}" --network vcan0 --pc pc1 >"$tmp/install2.log" 2>&1 \
    || { cat "$tmp/install2.log"; fail "install.sh --root --network vcan0 --pc pc1"; }
snapshot() { (cd "$1" && find . -path ./usr/lib/systemd/system -prune -o -printf '%p %m %s\n' | sort
    find etc usr/local -type f -exec md5sum {} + | sort); }
snapshot "$root" >"$tmp/before"
"$here/install.sh" "${install_args[@]}" --network vcan0 --pc pc1 >"$tmp/install3.log" 2>&1 \
    || { cat "$tmp/install3.log"; fail "install.sh, second identical run"; }
grep -q '^== nothing to change' "$tmp/install3.log" \
    || { cat "$tmp/install3.log"; fail "install.sh is not idempotent (second run changed something)"; }
"$here/install.sh" "${install_args[@]}" --network can0 --can-if vcan0 --pc pc2 --dry-run >"$tmp/dry.log" 2>&1 \
    || { cat "$tmp/dry.log"; fail "install.sh --dry-run"; }
snapshot "$root" >"$tmp/after"
cmp -s "$tmp/before" "$tmp/after" || fail "install.sh: a second run or --dry-run changed the staging root"
getent_root() { grep -q "^shieldpose:" "$root/etc/passwd" && [ -d "$root/run/shieldpose/iceoryx2" ] \
    && [ -d "$root/var/log/shieldpose" ] && [ -d "$root/etc/shieldpose/tls" ]; }
getent_root || fail "install.sh: sysusers/tmpfiles did not create the user and directories"
[ -L "$root/etc/systemd/system/shieldpose.target.wants/shieldposed.service" ] \
    || fail "install.sh --enable: shieldposed.service is not wanted by shieldpose.target"
[ ! -e "$root/etc/systemd/system/shieldpose.target.wants/shieldpose-control.service" ] \
    || fail "install.sh --enable must not enable shieldpose-control.service"
[ ! -e "$root/etc/systemd/system/shieldpose.target.wants/shieldpose-bridge.service" ] \
    || fail "install.sh --enable must not enable shieldpose-bridge.service"
# bridge.toml must name the key where the drop-in's LoadCredential= puts it
# (/run/credentials/<unit>/<id>), with this PC's name and certificate, and the drop-in
# must load /etc/shieldpose/tls/<pc>.key.
python3 - "$root" "$cred_key" <<'EOF' || fail "install.sh: bridge.toml and 10-tls-key.conf disagree"
import re, sys, tomllib
root, cred_key = sys.argv[1], sys.argv[2]
cfg = tomllib.load(open(f"{root}/etc/shieldpose/bridge.toml", "rb"))
dropin = open(f"{root}/etc/systemd/system/shieldpose-bridge.service.d/10-tls-key.conf").read()
creds = re.findall(r"^LoadCredential=([^:\n]+):(\S+)$", dropin, re.M)
pc, tls = cfg["bridge"]["pc"], cfg["zenoh"]["tls"]
errors = []
if creds != [("pc.key", f"/etc/shieldpose/tls/{pc}.key")]:
    errors.append(f"10-tls-key.conf loads {creds}, expected pc.key from /etc/shieldpose/tls/{pc}.key")
elif tls["key"] != f"/run/credentials/shieldpose-bridge.service/{creds[0][0]}" or tls["key"] != cred_key:
    errors.append(f"bridge.toml zenoh.tls.key = {tls['key']!r}, not the credential {cred_key}")
if (pc, tls["cert"]) != ("pc1", "/etc/shieldpose/tls/pc1.pem"):
    errors.append(f"bridge.toml pc = {pc!r}, cert = {tls['cert']!r}: expected pc1 and its certificate")
if cfg.get("ipc", {}).get("iceoryx2_config") != "/etc/shieldpose/iceoryx2.toml":
    errors.append("bridge.toml: ipc.iceoryx2_config is not switched on")
for e in errors:
    print("   " + e)
sys.exit(1 if errors else 0)
EOF
[ "$failed" != "$failed_before" ] || echo "   ok (installed, idempotent, dry run inert, bridge key credential wired)"

echo "== install.sh --role surface --root (second staging root)"
failed_before=$failed
surface_args=(--role surface --root "$surface" --bin-dir "$tmp/bin" --enable)
"$here/install.sh" "${surface_args[@]}" >"$tmp/surface1.log" 2>&1 \
    || { cat "$tmp/surface1.log"; fail "install.sh --role surface"; }
snapshot "$surface" >"$tmp/surface-before"
"$here/install.sh" "${surface_args[@]}" >"$tmp/surface2.log" 2>&1 \
    || { cat "$tmp/surface2.log"; fail "install.sh --role surface, second identical run"; }
grep -q '^== nothing to change' "$tmp/surface2.log" \
    || { cat "$tmp/surface2.log"; fail "install.sh --role surface is not idempotent"; }
"$here/install.sh" "${surface_args[@]}" --dry-run >"$tmp/surface-dry.log" 2>&1 \
    || { cat "$tmp/surface-dry.log"; fail "install.sh --role surface --dry-run"; }
snapshot "$surface" >"$tmp/surface-after"
cmp -s "$tmp/surface-before" "$tmp/surface-after" \
    || fail "install.sh --role surface: a second run or --dry-run changed the staging root"
{ grep -q "^shieldpose:" "$surface/etc/passwd" && [ -d "$surface/etc/shieldpose/tls" ] \
    && [ -f "$surface/etc/shieldpose/surface.toml" ]; } \
    || fail "install.sh --role surface: no user, /etc/shieldpose/tls or surface.toml"
{ [ -L "$surface/etc/systemd/system/shieldpose-surface.target.wants/shieldpose-face.service" ] \
    && [ -L "$surface/etc/systemd/system/multi-user.target.wants/shieldpose-surface.target" ]; } \
    || fail "install.sh --role surface --enable: shieldpose-face is not wanted by shieldpose-surface.target"
for f in usr/local/bin/shieldposed etc/systemd/system/shieldposed.service \
    etc/systemd/system/shieldpose.target etc/shieldpose/iceoryx2.toml run/shieldpose; do
    [ ! -e "$surface/$f" ] || fail "install.sh --role surface installed a support PC's /$f"
done
if "$here/install.sh" --role surface --root "$surface" --bin-dir "$tmp/bin" --can-if can0 --dry-run \
    >"$tmp/surface-bad.log" 2>&1; then
    fail "install.sh --role surface accepted --can-if"
fi
# One machine with both roles (bench): each target keeps to its own units.
"$here/install.sh" --role surface --root "$root" --bin-dir "$tmp/bin" --enable >"$tmp/both.log" 2>&1 \
    || { cat "$tmp/both.log"; fail "install.sh --role surface on the support PC's root"; }
{ [ ! -e "$root/etc/systemd/system/shieldpose.target.wants/shieldpose-face.service" ] \
    && [ -L "$root/etc/systemd/system/shieldpose-surface.target.wants/shieldpose-face.service" ] \
    && [ "$(ls "$root/etc/systemd/system/shieldpose-surface.target.wants")" = shieldpose-face.service ]; } \
    || fail "both roles on one machine: shieldpose.target and shieldpose-surface.target share units"
[ "$failed" != "$failed_before" ] \
    || echo "   ok (installed, idempotent, dry run inert, no support PC units, roles apart)"

echo "== systemd-analyze verify"
cd "$tmp"
verify() {
    local dir=$1
    shift
    if ! systemd-analyze verify --root="$dir" --man=no --generators=no --recursive-errors=no \
        "$@" >"$tmp/verify.log" 2>&1 || [ -s "$tmp/verify.log" ]; then
        cat "$tmp/verify.log"
        fail "systemd-analyze verify $*"
    else
        echo "   ok: $*"
    fi
}
verify "$root" "${units[@]}"
verify "$surface" "${surface_units[@]}"

echo "== systemd-analyze security --offline=true (exposure, lower is better)"
declare -A unit_root=()
for unit in "${units[@]}"; do unit_root[$unit]=$root; done
for unit in "${surface_units[@]}"; do unit_root[$unit]=$surface; done
for unit in "${units[@]}" "${surface_units[@]}"; do
    [ -n "${max_exposure[$unit]:-}" ] || continue
    out=$(systemd-analyze security --offline=true --root="${unit_root[$unit]}" --no-pager "$unit" 2>&1 || true)
    score=$(printf '%s\n' "$out" | sed -n 's/^→ Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
    if [ -z "$score" ]; then
        printf '%s\n' "$out"; fail "no exposure score for $unit"; continue
    fi
    verdict=$(printf '%s\n' "$out" | sed -n 's/^→ Overall exposure level for [^:]*: [0-9.]* \([A-Z]*\).*/\1/p')
    printf '   %-28s %s %-7s (max %s)\n' "$unit" "$score" "$verdict" "${max_exposure[$unit]}"
    if ! python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) <= float(sys.argv[2]) else 1)" \
        "$score" "${max_exposure[$unit]}"; then
        fail "$unit exposure $score is above the recorded ${max_exposure[$unit]}"
    fi
done

echo "== iceoryx2.toml keys (iceoryx2 0.10 config.rs)"
python3 - "$here/iceoryx2.toml" "$repo/Cargo.lock" <<'EOF' || fail "iceoryx2.toml"
import glob, os, re, sys, tomllib

# Key paths of iceoryx2 0.10.0's Config (src/config.rs, serde kebab-case; a
# Duration is a table {secs, nanos}). The source in the cargo registry, when
# present, is parsed too, so a version bump in Cargo.lock shows up here.
DUR = {"secs", "nanos"}
KNOWN = {
    "global": {"root-path", "prefix", "creation-timeout", "service", "node"},
    "global.creation-timeout": DUR,
    "global.service": {"flatbuffer-schema-path", "directory", "data-segment-suffix",
        "static-config-storage-suffix", "dynamic-config-storage-suffix", "connection-suffix",
        "event-connection-suffix", "blackboard-mgmt-suffix", "blackboard-data-suffix",
        "type-definition-suffix", "cleanup-dead-nodes-on-open"},
    "global.node": {"directory", "monitor-suffix", "static-config-suffix", "service-tag-suffix",
        "port-tag-suffix", "global-mgmt-suffix", "cleanup-dead-nodes-on-creation",
        "cleanup-dead-nodes-on-destruction"},
    "defaults": {"publish-subscribe", "event", "request-response", "blackboard"},
    "defaults.publish-subscribe": {"max-subscribers", "max-publishers", "max-nodes",
        "subscriber-max-buffer-size", "subscriber-max-borrowed-samples",
        "publisher-max-loaned-samples", "publisher-history-size", "enable-safe-overflow",
        "backpressure-strategy", "subscriber-expired-connection-buffer",
        "publisher-allocation-strategy"},
    "defaults.event": {"max-listeners", "max-notifiers", "max-nodes", "event-id-max-value",
        "deadline", "notifier-created-event", "notifier-dropped-event", "notifier-dead-event"},
    "defaults.event.deadline": DUR,
    "defaults.request-response": {"enable-safe-overflow-for-requests",
        "enable-safe-overflow-for-responses", "max-active-requests-per-client",
        "max-response-buffer-size", "max-servers", "max-clients", "max-nodes",
        "max-borrowed-responses-per-pending-response", "max-loaned-requests",
        "server-max-loaned-responses-per-request", "client-backpressure-strategy",
        "server-backpressure-strategy", "client-expired-connection-buffer",
        "enable-fire-and-forget-requests", "server-expired-connection-buffer",
        "client-allocation-strategy", "server-allocation-strategy"},
    "defaults.blackboard": {"max-readers", "max-nodes"},
}
ROOT = {"global", "defaults"}
STRUCT_OF = {"global": "Global", "global.service": "Service", "global.node": "Node",
    "defaults": "Defaults", "defaults.publish-subscribe": "PublishSubscribe",
    "defaults.event": "Event", "defaults.request-response": "RequestResonse",
    "defaults.blackboard": "Blackboard"}
ENUMS = {"backpressure-strategy": {"RetryUntilDelivered", "DiscardData"},
    "allocation-strategy": {"BestFit", "PowerOfTwo", "Static"}}

errors = []
config_path, lock_path = sys.argv[1], sys.argv[2]

# Cross-check KNOWN against the registry source of the locked iceoryx2 version.
version = None
try:
    lock = tomllib.load(open(lock_path, "rb"))
    version = next((p["version"] for p in lock.get("package", []) if p["name"] == "iceoryx2"), None)
except OSError:
    pass
home = os.environ.get("CARGO_HOME", os.path.expanduser("~/.cargo"))
sources = sorted(glob.glob(f"{home}/registry/src/*/iceoryx2-{version}/src/config.rs")) if version else []
if version and not version.startswith("0.10."):
    errors.append(f"Cargo.lock has iceoryx2 {version}: review iceoryx2.toml and this key list")
if sources:
    text = open(sources[0]).read()
    for path, struct in STRUCT_OF.items():
        m = re.search(r"pub struct %s \{(.*?)\n\}" % struct, text, re.S)
        if not m:
            errors.append(f"config.rs: struct {struct} not found"); continue
        fields = {f.replace("_", "-") for f in
                  re.findall(r"^\s*(?:pub\s+)?([a-z_]+)\s*:", m.group(1), re.M)}
        if fields != KNOWN[path]:
            errors.append(f"config.rs {struct} fields {sorted(fields ^ KNOWN[path])} differ from the list here")
    print(f"   key list cross-checked against iceoryx2 {version} source")
else:
    print(f"   (iceoryx2 {version or '?'} source not found: embedded 0.10.0 key list only)")

cfg = tomllib.load(open(config_path, "rb"))
def walk(table, path):
    for key, value in table.items():
        where = f"{path}.{key}" if path else key
        allowed = KNOWN.get(path, ROOT) if path else ROOT
        if key not in allowed:
            errors.append(f"unknown key {where}"); continue
        if isinstance(value, dict):
            if where not in KNOWN:
                errors.append(f"{where} must not be a table"); continue
            walk(value, where)
        elif where in KNOWN:
            errors.append(f"{where} must be a table")
        else:
            kind = "backpressure-strategy" if key.endswith("backpressure-strategy") else \
                   "allocation-strategy" if key.endswith("allocation-strategy") else None
            if kind and value not in ENUMS[kind]:
                errors.append(f"{where} = {value!r}: one of {sorted(ENUMS[kind])}")
walk(cfg, "")
for dur in ("global.creation-timeout", "defaults.event.deadline"):
    a, b = dur.rsplit(".", 1)
    t = cfg
    for part in a.split("."):
        t = t.get(part, {})
    if b in t and set(t[b]) != DUR:
        errors.append(f"{dur} needs both secs and nanos")
g = cfg.get("global", {})
if not str(g.get("root-path", "")).startswith("/run/shieldpose/"):
    errors.append("global.root-path must be under /run/shieldpose/ (the units' RuntimeDirectory)")
for e in errors:
    print("   " + e)
if not errors:
    print("   ok: every key is an iceoryx2 0.10 key; root-path", g["root-path"], "prefix", g.get("prefix"))
sys.exit(1 if errors else 0)
EOF

echo "== network/ keys (this systemd's own tables)"
python3 - "$here/network" <<'EOF' || fail "network/"
import glob, os, re, sys

def table(binaries):
    for b in binaries:
        if os.path.exists(b):
            data = open(b, "rb").read()
            return b, {m.decode() for m in re.findall(rb"[A-Z][A-Za-z]+\.[A-Z][A-Za-z0-9]+", data)}
    return None, None

networkd = table(["/usr/lib/systemd/systemd-networkd", "/lib/systemd/systemd-networkd"])
udevd = table(["/usr/lib/systemd/systemd-udevd", "/lib/systemd/systemd-udevd", "/usr/bin/udevadm"])
errors = []
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*"))):
    name = os.path.basename(path)
    binary, known = udevd if name.endswith(".link") else networkd
    if known is None:
        print(f"   {name}: skipped ({'systemd-udevd' if name.endswith('.link') else 'systemd-networkd'} not installed)")
        continue
    section, keys = None, []
    for lineno, line in enumerate(open(path), 1):
        line = line.strip()
        if not line or line[0] in "#;":
            continue
        if line.startswith("["):
            section = line.strip("[]"); continue
        key = line.split("=", 1)[0].strip()
        if f"{section}.{key}" not in known:
            errors.append(f"{name}:{lineno}: {section}.{key} unknown to {binary}")
        keys.append(key)
    print(f"   {name}: {len(keys)} keys ok" if not any(e.startswith(name) for e in errors) else f"   {name}: errors")
for e in errors:
    print("   " + e)
sys.exit(1 if errors else 0)
EOF

if [ "$failed" = 0 ]; then echo "== systemd/check.sh: all checks passed"; else echo "== systemd/check.sh: FAILED"; fi
exit "$failed"
