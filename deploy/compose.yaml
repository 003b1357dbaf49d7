# The swoop planning service as one container, its SQLite database on a named
# volume. From the repository root:
#
#   docker compose -f deploy/compose.yaml up -d --build
#
# Paths below are relative to this file (deploy/), so the build context ".."
# is the repository root the Dockerfile expects.
name: swoop

services:
  swoop-server:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: swoop-server:latest
    restart: unless-stopped
    ports:
      - "50051:50051" # gRPC
      - "8080:8080"   # REST, /healthz, /readyz
    environment:
      SWOOP_DATABASE: sqlite:///var/lib/swoop/swoop.db
      SWOOP_GRPC_ADDR: 0.0.0.0:50051
      SWOOP_HTTP_ADDR: 0.0.0.0:8080 # also tells swoop-healthcheck which port to probe
      SWOOP_WORKERS: "1"
      SWOOP_LEASE_S: "15"
      SWOOP_LOG_FORMAT: text # json for a log collector
      SWOOP_LOG: info
      # Required on a public address: comma-separated name:role:secret
      # (roles reader, vehicle, operator). Put it in deploy/.env, not here:
      #   SWOOP_API_KEYS=ops:operator:<secret>,fleet:vehicle:<secret>
      SWOOP_API_KEYS: ${SWOOP_API_KEYS:?set SWOOP_API_KEYS in deploy/.env (name:role:secret,...)}
    volumes:
      - swoop-data:/var/lib/swoop
    # SIGTERM starts a graceful shutdown; give in-flight requests and the
    # training workers 30 s before Docker sends SIGKILL (its default is 10 s).
    stop_signal: SIGTERM
    stop_grace_period: 30s
    # Same probe as the image's HEALTHCHECK (GET /readyz via bash /dev/tcp),
    # restated so `depends_on: condition: service_healthy` works as written.
    healthcheck:
      test: ["CMD", "swoop-healthcheck"]
      interval: 10s
      timeout: 5s
      start_period: 30s
      retries: 3

volumes:
  swoop-data:
