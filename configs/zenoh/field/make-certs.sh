#!/bin/sh
# Makes the TLS files of team t1's field kit with openssl, into tls/ beside this script: a CA
# (ca.pem; ca-key.pem signs, keep it off the field machines) and the router's key and certificate for
# DNS:VESSEL, signed by the CA. Run once: sh make-certs.sh
set -eu
cd "$(dirname "$0")"
if [ -e tls/ca.pem ]; then echo "tls/ca.pem exists: remove tls/ to make new certificates" >&2; exit 1; fi
mkdir -p tls
cd tls
printf 'subjectAltName = DNS:VESSEL\n' > san.ext
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -keyout ca-key.pem -out ca.pem -days 365 -subj /CN=auvtb-t1-ca
openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -keyout router-key.pem -out router.csr -subj /CN=VESSEL
openssl x509 -req -in router.csr -CA ca.pem -CAkey ca-key.pem -CAcreateserial -out router-cert.pem -days 365 -extfile san.ext
rm -f router.csr san.ext ca.srl
echo "made tls/ca.pem, tls/ca-key.pem, tls/router-key.pem, tls/router-cert.pem (DNS:VESSEL)"
