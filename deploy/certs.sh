#!/usr/bin/env bash
# Makes the certificates of a fleet's mutual TLS over zenoh (docs/results.md "Access", docs/hosts.md):
# a certificate authority and one certificate per role, each with the role as its common
# name, which the router's access control matches against its rules.
#
#   deploy/certs.sh DIR [ROLE...]
#
# writes DIR/ca.pem (the authority every process trusts), DIR/ca.key (keep it off the
# fleet's hosts), and DIR/ROLE.pem + DIR/ROLE.key for each ROLE (default: router
# learner shard actor evaluator coordinator). Keys are P-256, certificates last 365 days
# (DEADEND_CERT_DAYS). An existing authority in DIR is reused, so roles can be added
# later; delete DIR to start a new one. Needs openssl (deploy/setup.sh installs it).
set -euo pipefail
if [[ $# -lt 1 || $1 == -h || $1 == --help ]]; then
    sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
dir=$1
shift
roles=("$@")
if [[ ${#roles[@]} -eq 0 ]]; then
    roles=(router learner shard actor evaluator coordinator)
fi
days=${DEADEND_CERT_DAYS:-365}
command -v openssl >/dev/null || {
    echo "deploy/certs.sh: openssl is missing (deploy/setup.sh installs it)" >&2
    exit 1
}
mkdir -p "$dir"
umask 077
if [[ ! -f $dir/ca.pem || ! -f $dir/ca.key ]]; then
    openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
        -keyout "$dir/ca.key" -out "$dir/ca.pem" -days "$days" -subj "/CN=deadend-ca" \
        -addext "basicConstraints=critical,CA:TRUE" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
fi
for role in "${roles[@]}"; do
    if [[ ! $role =~ ^[a-z][a-z0-9-]*$ ]]; then
        echo "deploy/certs.sh: role names are lower-case words, not '$role'" >&2
        exit 2
    fi
    ext=$(mktemp)
    printf 'subjectAltName=DNS:%s,DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth,clientAuth\nbasicConstraints=CA:FALSE\n' "$role" >"$ext"
    openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
        -keyout "$dir/$role.key" -out "$dir/$role.csr" -subj "/CN=$role" 2>/dev/null
    openssl x509 -req -in "$dir/$role.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" \
        -CAcreateserial -out "$dir/$role.pem" -days "$days" -extfile "$ext" 2>/dev/null
    rm -f "$ext" "$dir/$role.csr"
done
rm -f "$dir/ca.srl"
echo "certificates for ${roles[*]} in $dir (authority $dir/ca.pem)"
