#!/usr/bin/env bash
# Installs shieldpose on a support PC: binaries, systemd units, configuration,
# the shieldpose system user and its directories. Idempotent: a second run
# changes nothing; configuration files that exist are never overwritten.
#
#   sudo systemd/install.sh [--dry-run] [--enable] [--can-if NAME|none]
#                           [--network can0|vcan0] [--bin-dir DIR] [--root DIR]
#
#   --dry-run         print what would be done, change nothing
#   --enable          enable shieldpose.target, shieldposed, shieldpose-log and
#                     shieldpose-alarm (shieldpose-control never: enable it by hand)
#   --can-if NAME     CAN interface the daemon and the control loop are ordered
#                     after (drop-in 10-can-link.conf; default can0), `none` for a
#                     candump source without CAN
#   --network IF      also install the systemd-networkd example for can0 (500 kbit/s)
#                     or vcan0 (bench) into /etc/systemd/network, not overwriting
#   --bin-dir DIR     where shieldposed and shieldpose are (default: target/release)
#   --root DIR        install into DIR as the file system root (staging, tests):
#                     sysusers/tmpfiles run with --root, no systemctl daemon-reload
#
# Build first: cargo build --release (this script runs no cargo).
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/.." && pwd)

dry_run=0
enable=0
can_if=can0
network=
bin_dir=$repo/target/release
root=

usage() { sed -n '2,/^set -euo/p' "$0" | sed -e '/^set -euo/d' -e 's/^# \{0,1\}//'; }
die() { echo "install.sh: $*" >&2; exit 2; }

while [ $# -gt 0 ]; do
    case $1 in
        --dry-run) dry_run=1 ;;
        --enable) enable=1 ;;
        --can-if) [ $# -ge 2 ] || die "--can-if needs a name"; can_if=$2; shift ;;
        --can-if=*) can_if=${1#*=} ;;
        --network) [ $# -ge 2 ] || die "--network needs can0 or vcan0"; network=$2; shift ;;
        --network=*) network=${1#*=} ;;
        --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a directory"; bin_dir=$2; shift ;;
        --bin-dir=*) bin_dir=${1#*=} ;;
        --root) [ $# -ge 2 ] || die "--root needs a directory"; root=$2; shift ;;
        --root=*) root=${1#*=} ;;
        -h|--help) usage; exit 0 ;;
        *) die "unknown argument '$1' (see --help)" ;;
    esac
    shift
done

case $network in ''|can0|vcan0) ;; *) die "--network takes can0 or vcan0, not '$network'" ;; esac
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

# put_text TEXT DST MODE POLICY: like put, for generated content.
put_text() {
    local tmp
    tmp=$(mktemp)
    printf '%s\n' "$1" >"$tmp"
    put "$tmp" "$2" "$3" "$4"
    rm -f "$tmp"
}

echo "== binaries"
for bin in shieldposed shieldpose; do
    if [ -x "$bin_dir/$bin" ]; then
        put "$bin_dir/$bin" /usr/local/bin/$bin 0755 overwrite
    elif [ "$dry_run" = 1 ]; then
        say "  missing    $bin_dir/$bin (cargo build --release first)"
    else
        die "$bin_dir/$bin not found: cargo build --release first (or --bin-dir)"
    fi
done

echo "== units"
for unit in shieldposed.service shieldpose-log.service shieldpose-alarm.service \
    shieldpose-control.service shieldpose.target; do
    put "$here/$unit" /etc/systemd/system/$unit 0644 overwrite
done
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

echo "== configuration (/etc/shieldpose, existing files kept)"
put "$here/iceoryx2.toml" /etc/shieldpose/iceoryx2.toml 0644 keep
# The daemon's and tools' own files come from config/examples/ once their crates
# ship them; until then write them by hand (see README.md beside this script).
for cfg in shieldposed.toml log.toml alarm.toml control.toml face.toml shieldpose.dbc \
    paper-support.toml; do
    if [ -e "$repo/config/examples/$cfg" ]; then
        # A new copy gets its commented `iceoryx2_config = ...` line switched on: under
        # these units a process must load /etc/shieldpose/iceoryx2.toml.
        put_text "$(sed -E 's|^#[[:space:]]*(iceoryx2_config[[:space:]]*=)|\1|' \
            "$repo/config/examples/$cfg")" /etc/shieldpose/$cfg 0644 keep
    elif [ ! -e "$root/etc/shieldpose/$cfg" ]; then
        say "  absent     /etc/shieldpose/$cfg (not in config/examples/ yet: write it by hand)"
    fi
done
for cfg in shieldposed.toml log.toml alarm.toml control.toml; do
    file=$root/etc/shieldpose/$cfg
    if [ -e "$file" ] && ! grep -q '^[[:space:]]*iceoryx2_config[[:space:]]*=' "$file"; then
        say "  WARNING    /etc/shieldpose/$cfg has no ipc.iceoryx2_config: it would not load" \
            "/etc/shieldpose/iceoryx2.toml and fail on /tmp/iceoryx2 (read-only in its unit)"
    fi
done

echo "== user and directories"
put "$here/sysusers.d/shieldpose.conf" /etc/sysusers.d/shieldpose.conf 0644 overwrite
put "$here/tmpfiles.d/shieldpose.conf" /etc/tmpfiles.d/shieldpose.conf 0644 overwrite
put "$here/README.md" /usr/local/share/doc/shieldpose/systemd.md 0644 overwrite
if [ -n "$root" ]; then
    # With --root a bare file name is looked up in the root's sysusers.d/tmpfiles.d.
    run systemd-sysusers --root="$root" shieldpose.conf
    run systemd-tmpfiles --root="$root" --create shieldpose.conf
else
    run systemd-sysusers /etc/sysusers.d/shieldpose.conf
    run systemd-tmpfiles --create /etc/tmpfiles.d/shieldpose.conf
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
        run systemctl --root="$root" enable shieldpose.target shieldposed.service \
            shieldpose-log.service shieldpose-alarm.service
    fi
elif [ -d /run/systemd/system ]; then
    run systemctl daemon-reload
    if [ "$enable" = 1 ]; then
        run systemctl enable shieldpose.target shieldposed.service \
            shieldpose-log.service shieldpose-alarm.service
    fi
else
    say "  systemd is not running here: no daemon-reload"
    if [ "$enable" = 1 ]; then
        run systemctl enable shieldpose.target shieldposed.service \
            shieldpose-log.service shieldpose-alarm.service
    fi
fi

if [ "$dry_run" = 1 ]; then
    echo "== dry run: nothing was changed"
elif [ "$changed" = 0 ]; then
    echo "== nothing to change: already installed"
else
    echo "== installed. Start: systemctl start shieldpose.target;" \
        "control loop (by hand): systemctl enable --now shieldpose-control"
fi
