# demd as a service: `docker compose -f docker/compose.yaml up -d` from the root of a clone.
# Before the first start, write the token every client must send (kept out of git):
#   mkdir -p docker/secrets && openssl rand -hex 32 > docker/secrets/dem_token
#   chmod 0644 docker/secrets/dem_token   # the server runs as uid 10001 and reads the file
# then: DEM_TOKEN=$(cat docker/secrets/dem_token) demctl --server 127.0.0.1:50051 submit CASE
name: dem
services:
  demd:
    image: dem:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: ["--listen", "0.0.0.0:50051", "--data", "/data"]
    ports:
      # Published on the host's loopback only, which is why plaintext is allowed below. To serve
      # other machines, mount a TLS key pair (dem_tls_cert, dem_tls_key: see the commented
      # lines), publish "50051:50051" and drop DEM_ALLOW_PLAINTEXT_REMOTE.
      - "127.0.0.1:50051:50051"
    environment:
      DEM_ALLOW_PLAINTEXT_REMOTE: "1"
      DEM_SLOTS: "1"            # jobs that run at once
    # Or the token from an env file holding DEM_TOKEN=... instead of the secret:
    # env_file: secrets/dem.env
    secrets:
      - dem_token             # /run/secrets/dem_token: demd --token-file
      # - dem_tls_cert        # /run/secrets/dem_tls_cert: demd --tls-cert
      # - dem_tls_key         # /run/secrets/dem_tls_key: demd --tls-key
    volumes:
      - dem-data:/data        # job store, results and checkpoints
    healthcheck:
      test: ["CMD", "dem-healthcheck"]   # demctl health: 0 when SERVING
      interval: 30s
      timeout: 5s
      start_period: 15s
      retries: 3
    # SIGTERM: demd stops its jobs at a checkpoint; they resume at the next start.
    stop_grace_period: 60s
    restart: unless-stopped

secrets:
  dem_token:
    file: ./secrets/dem_token
  # dem_tls_cert:
  #   file: ./secrets/dem_tls_cert
  # dem_tls_key:
  #   file: ./secrets/dem_tls_key

volumes:
  dem-data:
