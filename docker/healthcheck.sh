#!/bin/sh
# dem-healthcheck: the image's HEALTHCHECK. Exit 0 when demd answers grpc.health.v1 SERVING
# (`demctl health`; health checks need no token).
#   DEM_HEALTH_ADDR  address to check (default 127.0.0.1:50051, or localhost:50051 over TLS)
#   TLS              used when the certificate dem-entrypoint serves is present ($DEM_TLS_CERT,
#                    else /run/secrets/dem_tls_cert): checked against $DEM_TLS_CA, else that
#                    certificate itself (self-signed); the certificate must then name the host
#                    of DEM_HEALTH_ADDR (e.g. a subjectAltName DNS:localhost).
set -eu
cert=${DEM_TLS_CERT:-${DEM_SECRETS_DIR:-/run/secrets}/dem_tls_cert}
if [ -r "$cert" ]; then
  exec demctl --server "${DEM_HEALTH_ADDR:-localhost:50051}" --tls-ca "${DEM_TLS_CA:-$cert}" health
fi
exec demctl --server "${DEM_HEALTH_ADDR:-127.0.0.1:50051}" health
