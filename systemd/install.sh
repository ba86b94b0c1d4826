#!/usr/bin/env bash
# Installs shieldpose on a support PC (or, with --role surface, on the surface
# host): binaries, systemd units, configuration, the shieldpose system user and
# its directories. Idempotent: a second run changes nothing; configuration files
# that exist are never overwritten.
#
#   sudo systemd/install.sh [--role support|surface] [--dry-run] [--enable]
#                           [--can-if NAME|none] [--network can0|vcan0] [--pc NAME]
#                           [--bin-dir DIR] [--root DIR]
#
#   --role ROLE       support (default): shieldposed and the tools of a support PC,
#                     shieldpose.target, the bridge to the surface;
#                     surface: shieldpose face (Zenoh router, web page, history) and
#                     shieldpose-surface.target. A machine may get both (two runs).
#   --dry-run         print what would be done, change nothing
#   --enable          support: enable shieldpose.target, shieldposed, shieldpose-log
#                     and shieldpose-alarm (shieldpose-control and shieldpose-bridge
#                     never: enable them by hand); surface: enable
#                     shieldpose-surface.target and shieldpose-face
#   --can-if NAME     (support) CAN interface the daemon and the control loop are
#                     ordered after (drop-in 10-can-link.conf; default can0), `none`
#                     for a candump source without CAN
#   --network IF      (support) also install the systemd-networkd example for can0
#                     (500 kbit/s) or vcan0 (bench) into /etc/systemd/network, not
#                     overwriting
#   --pc NAME         (support) this PC's name on the face network = its certificate's
#                     common name: the bridge's key credential is loaded from
#                     /etc/shieldpose/tls/NAME.key (drop-in 10-tls-key.conf), and a new
#                     bridge.toml gets `pc = NAME`. Default: `pc` of the installed
#                     /etc/shieldpose/bridge.toml, else the example's
#   --bin-dir DIR     where shieldposed and shieldpose are (default: target/release)
#   --root DIR        install into DIR as the file system root (staging, tests):
#                     sysusers/tmpfiles run with --root, no systemctl daemon-reload
#
# Build first: cargo build --release (this script runs no cargo).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/.." && pwd)

role=support
dry_run=0
enable=0
can_if=can0
can_if_set=0
network=
pc=
bin_dir=$repo/target/release
root=

usage() { sed -n '2,/^set -euo/p' "$0" | sed -e '/^set -euo/d' -e 's/^# \{0,1\}//'; }
die() { echo "install.sh: $*" >&2; exit 2; }

while [ $# -gt 0 ]; do
    case $1 in
        --role) [ $# -ge 2 ] || die "--role needs support or surface"; role=$2; shift ;;
        --role=*) role=${1#*=} ;;
        --dry-run) dry_run=1 ;;
        --enable) enable=1 ;;
        --can-if) [ $# -ge 2 ] || die "--can-if needs a name"; can_if=$2; can_if_set=1; shift ;;
        --can-if=*) can_if=${1#*=}; can_if_set=1 ;;
        --network) [ $# -ge 2 ] || die "--network needs can0 or vcan0"; network=$2; shift ;;
        --network=*) network=${1#*=} ;;
        --pc) [ $# -ge 2 ] || die "--pc needs a name"; pc=$2; shift ;;
        --pc=*) pc=${1#*=} ;;
        --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a directory"; bin_dir=$2; shift ;;
        --bin-dir=*) bin_dir=${1#*=} ;;
        --root) [ $# -ge 2 ] || die "--root needs a directory"; root=$2; shift ;;
        --root=*) root=${1#*=} ;;
        -h|--help) usage; exit 0 ;;
        *) die "unknown argument '$1' (see --help)" ;;
    esac
    shift
done

case $role in support|surface) ;; *) die "--role takes support or surface, not '$role'" ;; esac
if [ "$role" = surface ]; then
    [ "$can_if_set" = 0 ] || die "--can-if is for --role support (the surface has no CAN)"
    [ -z "$network" ] || die "--network is for --role support (the surface has no CAN)"
    [ -z "$pc" ] || die "--pc is for --role support"
fi
case $network in ''|can0|vcan0) ;; *) die "--network takes can0 or vcan0, not '$network'" ;; esac
# A PC name is a Zenoh key chunk and a certificate common name (config/src/zenoh.rs
# check_name): it goes into file names and sed replacements unescaped.
if [ -n "$pc" ] && ! [[ $pc =~ ^[A-Za-z0-9_-]{1,32}$ ]]; then
    die "--pc '$pc': 1 to 32 letters, digits, _ or -"
fi
# Interface names go into a device unit name unescaped: keep to the characters
# that need no systemd-escape (a Linux interface name is at most 15 bytes).
if [ "$can_if" != none ] && ! [[ $can_if =~ ^[A-Za-z0-9_]{1,15}$ ]]; then
    die "--can-if '$can_if': use letters, digits and _ only (or none)"
fi
if [ -n "$root" ]; then
    [ -d "$root" ] || die "--root $root is not a directory"
    root=$(cd "$root" && pwd)
fi
if [ "$dry_run" = 0 ] && [ -z "$root" ] && [ "$(id -u)" != 0 ]; then
    die "run as root (or with --dry-run / --root DIR)"
fi

changed=0
say() { echo "$*"; }
# run CMD...: print it, run it unless --dry-run.
run() {
    say "+ $*"
    if [ "$dry_run" = 0 ]; then "$@"; fi
}
# quiet CMD...: run it unless --dry-run (put/put_text have said what it does).
quiet() {
    if [ "$dry_run" = 0 ]; then "$@"; fi
}

# put SRC DST MODE overwrite|keep: install one file. `overwrite` replaces a
# different file (units, binaries: ours), `keep` leaves an existing one alone
# (configuration: the site's).
put() {
    local src=$1 dst=$root$2 mode=$3 policy=$4
    if [ -e "$dst" ]; then
        if cmp -s "$src" "$dst"; then
            say "  unchanged  $2"
            # Still fix the mode of an identical file.
            if [ "$(stat -c %a "$dst")" != "${mode#0}" ]; then changed=1; run chmod "$mode" "$dst"; fi
            return
        fi
        if [ "$policy" = keep ]; then
            say "  kept       $2 (exists and differs from the shipped file)"
            return
        fi
    fi
    changed=1
    if [ -e "$dst" ]; then say "  replace    $2"; else say "  install    $2"; fi
    quiet install -D -m "$mode" "$src" "$dst"
}

# toml_get FILE SECTION KEY: the string value of KEY in [SECTION] ("" for the top
# level), empty when there is none. Enough for reading back our own flat files;
# the programs check them fully at start-up.
toml_get() {
    awk -v want_sec="$2" -v want_key="$3" '
        /^[[:space:]]*\[/ {
            sec = $0; sub(/^[[:space:]]*\[+[[:space:]]*/, "", sec); sub(/[[:space:]]*\].*$/, "", sec); next
        }
        sec == want_sec && $0 ~ ("^[[:space:]]*" want_key "[[:space:]]*=[[:space:]]*\"") {
            v = $0; sub(/^[^"]*"/, "", v); sub(/".*$/, "", v); print v; exit
        }' "$1"
}

# put_text TEXT DST MODE POLICY: like put, for generated content.
put_text() {
    local tmp
    tmp=$(mktemp)
    printf '%s\n' "$1" >"$tmp"
    put "$tmp" "$2" "$3" "$4"
    rm -f "$tmp"
}

# The bridge's TLS key, as the credential systemd copies for the unit (10-tls-key.conf).
cred_key=/run/credentials/shieldpose-bridge.service/pc.key
if [ "$role" = support ]; then
    bins="shieldposed shieldpose"
    units="shieldposed.service shieldpose-log.service shieldpose-alarm.service
        shieldpose-control.service shieldpose-bridge.service shieldpose.target"
    enable_units="shieldpose.target shieldposed.service shieldpose-log.service shieldpose-alarm.service"
    tmpfiles=shieldpose.conf
    # This PC's name: --pc, else the installed bridge.toml's, else the example's.
    bridge_pc=$pc
    bridge_pc_from="--pc"
    for file in "$root/etc/shieldpose/bridge.toml" "$repo/config/examples/bridge.toml"; do
        if [ -z "$bridge_pc" ] && [ -e "$file" ]; then
            bridge_pc=$(toml_get "$file" bridge pc)
            bridge_pc_from=${file#"$root"}
            bridge_pc_from=${bridge_pc_from#"$repo/"}
            if [ -n "$bridge_pc" ] && ! [[ $bridge_pc =~ ^[A-Za-z0-9_-]{1,32}$ ]]; then
                say "WARNING: $bridge_pc_from has pc = \"$bridge_pc\", not a valid name: ignored"
                bridge_pc=
            fi
        fi
    done
else
    bins=shieldpose
    units="shieldpose-face.service shieldpose-surface.target"
    enable_units="shieldpose-surface.target shieldpose-face.service"
    tmpfiles=shieldpose-surface.conf
fi

echo "== binaries ($role)"
for bin in $bins; do
    if [ -x "$bin_dir/$bin" ]; then
        put "$bin_dir/$bin" /usr/local/bin/$bin 0755 overwrite
    elif [ "$dry_run" = 1 ]; then
        say "  missing    $bin_dir/$bin (cargo build --release first)"
    else
        die "$bin_dir/$bin not found: cargo build --release first (or --bin-dir)"
    fi
done

echo "== units"
for unit in $units; do
    put "$here/$unit" /etc/systemd/system/$unit 0644 overwrite
done
if [ "$role" = support ]; then
    for unit in shieldposed.service shieldpose-control.service; do
        dropin=/etc/systemd/system/$unit.d/10-can-link.conf
        if [ "$can_if" = none ]; then
            if [ -e "$root$dropin" ]; then changed=1; run rm -f "$root$dropin"; fi
            say "  none       $dropin (--can-if none)"
        else
            put_text "$(sed "s/can0/$can_if/g" "$here/shieldposed.service.d/10-can-link.conf")" \
                "$dropin" 0644 overwrite
        fi
    done
    dropin=/etc/systemd/system/shieldpose-bridge.service.d/10-tls-key.conf
    if [ -n "$bridge_pc" ]; then
        [ "$bridge_pc_from" != config/examples/bridge.toml ] \
            || say "  NOTE       PC name '$bridge_pc' from $bridge_pc_from: give this PC's with --pc NAME"
        put_text "$(sed -E "s|^(LoadCredential=pc\.key:/etc/shieldpose/tls/)pc1(\.key)$|\1$bridge_pc\2|" \
            "$here/shieldpose-bridge.service.d/10-tls-key.conf")" "$dropin" 0644 overwrite
    else
        say "  none       $dropin (no PC name: --pc NAME)"
    fi
fi

echo "== configuration (/etc/shieldpose, existing files kept)"
if [ "$role" = support ]; then
    put "$here/iceoryx2.toml" /etc/shieldpose/iceoryx2.toml 0644 keep
    # The daemon's and tools' own files come from config/examples/ once their crates
    # ship them; until then write them by hand (see README.md beside this script).
    for cfg in shieldposed.toml log.toml alarm.toml control.toml face.toml bridge.toml \
        shieldpose.dbc paper-support.toml; do
        if [ -e "$repo/config/examples/$cfg" ]; then
            # A new copy gets its commented `iceoryx2_config = ...` line switched on: under
            # these units a process must load /etc/shieldpose/iceoryx2.toml.
            text=$(sed -E 's|^#[[:space:]]*(iceoryx2_config[[:space:]]*=)|\1|' "$repo/config/examples/$cfg")
            if [ "$cfg" = bridge.toml ] && [ -n "$bridge_pc" ]; then
                # ... and a new bridge.toml this PC's name, certificate and key credential.
                text=$(printf '%s\n' "$text" | sed -E \
                    -e "s|^(pc[[:space:]]*=[[:space:]]*)\"[^\"]*\"|\1\"$bridge_pc\"|" \
                    -e "s|^(cert[[:space:]]*=[[:space:]]*)\"[^\"]*\"|\1\"/etc/shieldpose/tls/$bridge_pc.pem\"|" \
                    -e "s|^key[[:space:]]*=.*|key = \"$cred_key\"  # LoadCredential= of shieldpose-bridge.service.d/10-tls-key.conf|")
            fi
            put_text "$text" /etc/shieldpose/$cfg 0644 keep
        elif [ ! -e "$root/etc/shieldpose/$cfg" ]; then
            say "  absent     /etc/shieldpose/$cfg (not in config/examples/ yet: write it by hand)"
        fi
    done
    for cfg in shieldposed.toml log.toml alarm.toml control.toml bridge.toml; do
        file=$root/etc/shieldpose/$cfg
        if [ -e "$file" ] && ! grep -q '^[[:space:]]*iceoryx2_config[[:space:]]*=' "$file"; then
            say "  WARNING    /etc/shieldpose/$cfg has no ipc.iceoryx2_config: it would not load" \
                "/etc/shieldpose/iceoryx2.toml and fail on /tmp/iceoryx2 (read-only in its unit)"
        fi
    done
    file=$root/etc/shieldpose/bridge.toml
    if [ -e "$file" ] && [ -n "$bridge_pc" ]; then
        have_pc=$(toml_get "$file" bridge pc)
        if [ "$have_pc" != "$bridge_pc" ]; then
            say "  WARNING    /etc/shieldpose/bridge.toml has pc = \"$have_pc\" but 10-tls-key.conf loads" \
                "$bridge_pc.key ($bridge_pc_from): edit its pc and cert, or run again with --pc $have_pc"
        fi
        have_key=$(toml_get "$file" zenoh.tls key)
        if [ "$have_key" != "$cred_key" ]; then
            say "  NOTE       /etc/shieldpose/bridge.toml reads its key from $have_key, not from the" \
                "credential $cred_key: the shieldpose user must be able to read that file"
        fi
    fi
    if [ -n "$bridge_pc" ]; then
        key=/etc/shieldpose/tls/$bridge_pc.key
        if [ ! -e "$root$key" ]; then
            say "  todo       $key, $bridge_pc.pem, ca.pem (security/gen-certs.sh; the key" \
                "root:root 0600), then: systemctl enable --now shieldpose-bridge"
        elif (( 8#$(stat -c %a "$root$key") & 8#077 )); then
            say "  WARNING    $key is mode $(stat -c %a "$root$key"): chmod 0600 (systemd reads it as root)"
        fi
    fi
else
    if [ -e "$repo/config/examples/surface.toml" ]; then
        put "$repo/config/examples/surface.toml" /etc/shieldpose/surface.toml 0644 keep
    elif [ ! -e "$root/etc/shieldpose/surface.toml" ]; then
        say "  absent     /etc/shieldpose/surface.toml (not in config/examples/: write it by hand)"
    fi
    file=$root/etc/shieldpose/surface.toml
    [ -e "$file" ] || file=$repo/config/examples/surface.toml
    if [ -e "$file" ]; then
        missing=
        for key in ca cert key; do
            path=$(toml_get "$file" zenoh.tls $key)
            if [ -n "$path" ] && [ ! -e "$root$path" ]; then missing="$missing $path"; fi
        done
        if [ -n "$missing" ]; then
            say "  todo      $missing (security/gen-certs.sh; owner shieldpose, the key 0600)"
        fi
    fi
fi

echo "== user and directories"
put "$here/sysusers.d/shieldpose.conf" /etc/sysusers.d/shieldpose.conf 0644 overwrite
put "$here/tmpfiles.d/$tmpfiles" /etc/tmpfiles.d/$tmpfiles 0644 overwrite
put "$here/README.md" /usr/local/share/doc/shieldpose/systemd.md 0644 overwrite
if [ -n "$root" ]; then
    # With --root a bare file name is looked up in the root's sysusers.d/tmpfiles.d.
    run systemd-sysusers --root="$root" shieldpose.conf
    run systemd-tmpfiles --root="$root" --create $tmpfiles
else
    run systemd-sysusers /etc/sysusers.d/shieldpose.conf
    run systemd-tmpfiles --create /etc/tmpfiles.d/$tmpfiles
fi

if [ -n "$network" ]; then
    echo "== systemd-networkd ($network, existing files kept)"
    if [ "$network" = can0 ]; then files="80-can0.link 80-can0.network"; else files="80-vcan0.netdev 80-vcan0.network"; fi
    for file in $files; do
        put "$here/network/$file" /etc/systemd/network/$file 0644 keep
    done
    if [ "$network" = can0 ]; then
        say "  then: networkctl reload (udev applies 80-can0.link when the adapter next appears)"
    else
        say "  then: networkctl reload"
    fi
    if [ "$network" = vcan0 ] && [ "$can_if" = can0 ]; then
        say "  NOTE       --network vcan0 with --can-if can0: the daemon is ordered after can0, not vcan0"
    fi
fi

echo "== systemd"
if [ -n "$root" ]; then
    say "  --root: no daemon-reload"
    if [ "$enable" = 1 ]; then
        run systemctl --root="$root" enable $enable_units
    fi
elif [ -d /run/systemd/system ]; then
    run systemctl daemon-reload
    if [ "$enable" = 1 ]; then
        run systemctl enable $enable_units
    fi
else
    say "  systemd is not running here: no daemon-reload"
    if [ "$enable" = 1 ]; then
        run systemctl enable $enable_units
    fi
fi

if [ "$dry_run" = 1 ]; then
    echo "== dry run: nothing was changed"
elif [ "$changed" = 0 ]; then
    echo "== nothing to change: already installed"
elif [ "$role" = support ]; then
    echo "== installed. Start: systemctl start shieldpose.target;" \
        "control loop (by hand): systemctl enable --now shieldpose-control;" \
        "bridge (by hand, with its certificates): systemctl enable --now shieldpose-bridge"
else
    echo "== installed. Start: systemctl start shieldpose-surface.target"
fi
