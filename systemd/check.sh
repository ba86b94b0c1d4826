#!/usr/bin/env bash
# Offline checks of systemd/: needs systemd-analyze (252 here) and python3, not a
# running systemd, and touches nothing outside a temporary directory.
#
#   1. install.sh --root TMP with stub binaries (twice: the second run must change
#      nothing), and a --dry-run that must leave TMP as it was;
#   2. systemd-analyze verify on every unit as installed (with the can0 drop-ins):
#      any diagnostic at all fails, since verify exits 0 on unknown keys;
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
)
units=(shieldposed.service shieldpose-log.service shieldpose-alarm.service
    shieldpose-control.service shieldpose.target)

for tool in systemd-analyze python3; do
    command -v "$tool" >/dev/null || { echo "check.sh: $tool not found" >&2; exit 2; }
done

failed=0
fail() { echo "FAIL: $*"; failed=1; }

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
root=$tmp/root
mkdir -p "$root/usr/lib/systemd" "$tmp/bin"

# The targets and services our units refer to (sysinit.target, multi-user.target,
# systemd-networkd-wait-online@.service, ...) are looked up inside --root: give the
# staging root a copy of the host's vendor units.
host_units=
for dir in /usr/lib/systemd/system /lib/systemd/system; do
    if [ -d "$dir" ]; then host_units=$dir; break; fi
done
[ -n "$host_units" ] || { echo "check.sh: no systemd unit directory on this host" >&2; exit 2; }
cp -a "$host_units" "$root/usr/lib/systemd/system"

# Stub binaries at the ExecStart paths (verify checks that they are executable).
for bin in shieldposed shieldpose; do
    printf '#!/bin/sh\nexit 0\n' >"$tmp/bin/$bin"
    chmod 0755 "$tmp/bin/$bin"
done

echo "== install.sh --root (staging root, stub binaries)"
failed_before=$failed
install_args=(--root "$root" --bin-dir "$tmp/bin" --enable --can-if can0)
"$here/install.sh" "${install_args[@]}" --network can0 >"$tmp/install1.log" 2>&1 \
    || { cat "$tmp/install1.log"; fail "install.sh --root"; }
"$here/install.sh" "${install_args[@]}" --network vcan0 >"$tmp/install2.log" 2>&1 \
    || { cat "$tmp/install2.log"; fail "install.sh --root --network vcan0"; }
snapshot() { (cd "$root" && find . -path ./usr/lib/systemd/system -prune -o -printf '%p %m %s\n' | sort
    find etc usr/local -type f -exec md5sum {} + | sort); }
snapshot >"$tmp/before"
"$here/install.sh" "${install_args[@]}" --network vcan0 >"$tmp/install3.log" 2>&1 \
    || { cat "$tmp/install3.log"; fail "install.sh, second identical run"; }
grep -q '^== nothing to change' "$tmp/install3.log" \
    || { cat "$tmp/install3.log"; fail "install.sh is not idempotent (second run changed something)"; }
"$here/install.sh" "${install_args[@]}" --network can0 --can-if vcan0 --dry-run >"$tmp/dry.log" 2>&1 \
    || { cat "$tmp/dry.log"; fail "install.sh --dry-run"; }
snapshot >"$tmp/after"
cmp -s "$tmp/before" "$tmp/after" || fail "install.sh: a second run or --dry-run changed the staging root"
getent_root() { grep -q "^shieldpose:" "$root/etc/passwd" && [ -d "$root/run/shieldpose/iceoryx2" ] \
    && [ -d "$root/var/log/shieldpose" ]; }
getent_root || fail "install.sh: sysusers/tmpfiles did not create the user and directories"
[ -L "$root/etc/systemd/system/shieldpose.target.wants/shieldposed.service" ] \
    || fail "install.sh --enable: shieldposed.service is not wanted by shieldpose.target"
[ ! -e "$root/etc/systemd/system/shieldpose.target.wants/shieldpose-control.service" ] \
    || fail "install.sh --enable must not enable shieldpose-control.service"
[ "$failed" != "$failed_before" ] || echo "   ok (installed, idempotent, dry run inert)"

echo "== systemd-analyze verify"
cd "$tmp"
if ! systemd-analyze verify --root="$root" --man=no --generators=no --recursive-errors=no \
    "${units[@]}" >"$tmp/verify.log" 2>&1 || [ -s "$tmp/verify.log" ]; then
    cat "$tmp/verify.log"
    fail "systemd-analyze verify"
else
    echo "   ok: ${units[*]}"
fi

echo "== systemd-analyze security --offline=true (exposure, lower is better)"
for unit in "${units[@]}"; do
    [ -n "${max_exposure[$unit]:-}" ] || continue
    out=$(systemd-analyze security --offline=true --root="$root" --no-pager "$unit" 2>&1 || true)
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
