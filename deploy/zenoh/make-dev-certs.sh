#!/usr/bin/env bash
# Throwaway PKI for trying TLS / mutual TLS with the compose deployment. NOT for production.
#
#   deploy/zenoh/make-dev-certs.sh [OUT_DIR] [EXTRA_ROUTER_NAME...]
#
# Writes into OUT_DIR (default deploy/zenoh/certs, ignored by git):
#   ca.pem, ca-key.pem              a self-signed CA (10 days)
#   router.pem, router-key.pem      router certificate; subject alternative names `router` (the
#                                   compose service name), `localhost`, 127.0.0.1, ::1 and any
#                                   EXTRA_ROUTER_NAME (e.g. the host name robots dial)
#   client.pem, client-key.pem      client certificate (CN `diffuseloco-client`) for mutual TLS
# Keys are made readable by all (0644) so the non-root containers can read the bind mount:
# acceptable for a throwaway dev CA only.
set -euo pipefail
out="${1:-$(dirname "$0")/certs}"
shift || true
mkdir -p "$out"
cd "$out"
days=10

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

key ca-key.pem
openssl req -x509 -new -key ca-key.pem -sha256 -days "$days" -subj "/CN=diffuseloco dev CA" \
  -addext "basicConstraints=critical,CA:TRUE" \
  -addext "keyUsage=critical,keyCertSign,cRLSign" -out ca.pem

leaf() {  # name, common name, extended key usage, subjectAltName
  key "$1-key.pem"
  openssl req -new -key "$1-key.pem" -subj "/CN=$2" -out "$1.csr"
  printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature,keyEncipherment\nextendedKeyUsage=%s\n%s\n' \
    "$3" "$4" > "$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca-key.pem -CAcreateserial -sha256 \
    -days "$days" -extfile "$1.ext" -out "$1.pem" 2>/dev/null
  rm -f "$1.csr" "$1.ext"
}

sans="DNS:router,DNS:localhost,IP:127.0.0.1,IP:::1"
for name in "$@"; do sans="$sans,DNS:$name"; done
leaf router router serverAuth "subjectAltName=$sans"
leaf client diffuseloco-client clientAuth "subjectAltName=DNS:diffuseloco-client"
rm -f ca.srl
chmod 0644 ./*.pem
chmod 0600 ca-key.pem
echo "wrote $(pwd): ca.pem router.pem router-key.pem client.pem client-key.pem"
