#!/usr/bin/env bash
# Makes the certificates of one face's Zenoh network: a CA for the face, one certificate for the
# surface (router and commanding tools) and one per support PC. Every link is mutual TLS, and the
# surface's access control keys its rules on the certificates' common names (security/README.md).
#
#   security/gen-certs.sh OUT_DIR [--surface NAME] [--surface-san SANS] [--pcs "pc1 pc2 ..."]
#                                 [--days N] [--extra NAME ...]
#
#   OUT_DIR        written: ca.pem, ca.key (keep offline), <name>.pem, <name>.key per identity
#   --surface      common name of the surface identity (default: surface)
#   --surface-san  subjectAltName of the surface certificate, which the bridges verify against the
#                  host in their connect endpoint (default: DNS:localhost,IP:127.0.0.1), e.g.
#                  "DNS:surface.panel1.mine,IP:10.77.1.1,IP:10.77.2.1"
#   --pcs          support PC names = their certificates' common names (default: "pc1 pc2")
#   --extra        more identities signed by the CA (e.g. an operator station), repeatable
#   --days         validity (default: 825)
#
# An existing CA in OUT_DIR is reused (adding a PC later keeps the others' certificates valid).
# Keys are EC P-256, PKCS#8, mode 0600. Needs openssl.
set -euo pipefail

out=${1:?usage: gen-certs.sh OUT_DIR [--surface NAME] [--surface-san SANS] [--pcs "pc1 pc2"] [--days N]}
shift
surface=surface
surface_san="DNS:localhost,IP:127.0.0.1"
pcs="pc1 pc2"
days=825
extra=()
while [ $# -gt 0 ]; do
    case "$1" in
        --surface) surface=$2; shift 2 ;;
        --surface-san) surface_san=$2; shift 2 ;;
        --pcs) pcs=$2; shift 2 ;;
        --days) days=$2; shift 2 ;;
        --extra) extra+=("$2"); shift 2 ;;
        *) echo "gen-certs.sh: unknown option $1" >&2; exit 2 ;;
    esac
done
command -v openssl >/dev/null || { echo "gen-certs.sh: openssl is not installed" >&2; exit 2; }
for name in "$surface" $pcs "${extra[@]}"; do
    [[ "$name" =~ ^[A-Za-z0-9_-]{1,32}$ ]] || { echo "gen-certs.sh: bad name '$name' (1-32 of A-Z a-z 0-9 _ -)" >&2; exit 2; }
done
mkdir -p "$out"
umask 077
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

if [ ! -s "$out/ca.pem" ] || [ ! -s "$out/ca.key" ]; then
    key "$out/ca.key"
    openssl req -x509 -new -key "$out/ca.key" -sha256 -days "$days" -subj "/CN=shieldpose face CA" \
        -addext "basicConstraints=critical,CA:TRUE,pathlen:0" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" -out "$out/ca.pem"
    echo "gen-certs.sh: new CA $out/ca.pem"
fi

# issue NAME SAN
issue() {
    local name=$1 san=$2
    key "$out/$name.key"
    openssl req -new -key "$out/$name.key" -subj "/CN=$name" -out "$tmp/$name.csr"
    cat > "$tmp/$name.ext" <<EXT
basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=serverAuth,clientAuth
subjectAltName=$san
EXT
    openssl x509 -req -in "$tmp/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" -CAcreateserial \
        -CAserial "$tmp/ca.srl" -days "$days" -sha256 -extfile "$tmp/$name.ext" -out "$out/$name.pem" 2>/dev/null
    echo "gen-certs.sh: $out/$name.pem (CN=$name, $san)"
}

issue "$surface" "$surface_san"
for pc in $pcs; do issue "$pc" "DNS:$pc"; done
for name in "${extra[@]}"; do issue "$name" "DNS:$name"; done
chmod 0644 "$out"/*.pem
