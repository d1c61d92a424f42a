#!/usr/bin/env bash
# Make the worker pool's TLS files: one CA, and a certificate signed by it for each party
# (scheduler, api, worker).  Usage: make-tls.sh DIR [DAYS]; then copy ca.pem and each party's
# pair to /etc/regenlab/tls/ on its machines (keys readable by the regenlab user only).
set -euo pipefail
dir="$1"
days="${2:-825}"
mkdir -p "$dir"
cd "$dir"
umask 077
openssl req -x509 -newkey rsa:3072 -nodes -days "$days" -subj "/CN=RegenLab cluster CA" \
    -keyout ca.key -out ca.pem 2>/dev/null
for party in scheduler api worker; do
    openssl req -newkey rsa:3072 -nodes -subj "/CN=regenlab-$party" -keyout "$party.key" -out "$party.csr" 2>/dev/null
    openssl x509 -req -in "$party.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days "$days" -out "$party.pem" \
        2>/dev/null
    rm "$party.csr"
done
echo "made $dir/{ca,scheduler,api,worker}.pem and their keys (keep ca.key offline)"
