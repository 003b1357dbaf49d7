# syntax=docker/dockerfile:1
# The swoop planning service. Build from the repository root (the workspace
# is the build context):
#
#   docker build -f deploy/Dockerfile -t swoop-server .
#
# The syntax line above selects a BuildKit frontend for the cache mounts and
# the heredoc below; Docker 23+ uses BuildKit by default.

# ---- build ------------------------------------------------------------------
# Debian bookworm on both stages, so the binaries' glibc matches at run time.
# rust:1 tracks the newest stable toolchain; the workspace needs 1.85+. No
# protoc is needed (protox compiles the protos in build.rs) and SQLite is
# compiled from source by libsqlite3-sys, which the image's gcc covers.
FROM rust:1-bookworm AS builder
WORKDIR /src

# Any sqlx::query! macros check against the prepared .sqlx/ data in the
# repository instead of a live database.
ENV SQLX_OFFLINE=true

COPY . .

# The registry and target caches survive between builds; the binaries are
# copied out in the same step because a cache mount is not part of the layer.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/usr/local/cargo/git \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p swoop-server -p swoop-client \
    && mkdir -p /out \
    && cp target/release/swoop-server target/release/swoop /out/

# ---- run --------------------------------------------------------------------
FROM debian:bookworm-slim

# A fixed system uid/gid, so files on the volume stay owned by the same ids
# across rebuilds; no login shell, home is the data directory.
RUN groupadd --system --gid 10001 swoop \
    && useradd --system --uid 10001 --gid swoop --home-dir /var/lib/swoop --no-create-home \
       --shell /usr/sbin/nologin swoop \
    && install -d -o swoop -g swoop -m 0750 /var/lib/swoop

COPY --from=builder /out/swoop-server /out/swoop /usr/local/bin/

# Readiness probe with nothing but bash (the slim image has no curl or wget):
# GET /readyz over /dev/tcp and expect "HTTP/1.x 200". The port is taken from
# SWOOP_HTTP_ADDR so a moved HTTP listener is still probed.
COPY --chmod=0755 <<'EOF' /usr/local/bin/swoop-healthcheck
#!/bin/bash
set -eu
addr="${SWOOP_HTTP_ADDR:-0.0.0.0:8080}"
exec 3<>"/dev/tcp/127.0.0.1/${addr##*:}"
printf 'GET /readyz HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n' >&3
IFS= read -r -t 5 status <&3
[[ "$status" == "HTTP/1."?" 200"* ]]
EOF

# Settings come from SWOOP_* variables (or flags after the image name, or a
# --config file mounted into the container). The database lives on the volume.
ENV SWOOP_DATABASE=sqlite:///var/lib/swoop/swoop.db \
    SWOOP_GRPC_ADDR=0.0.0.0:50051 \
    SWOOP_HTTP_ADDR=0.0.0.0:8080 \
    SWOOP_LOG=info

USER swoop:swoop
WORKDIR /var/lib/swoop
VOLUME ["/var/lib/swoop"]
EXPOSE 50051 8080

HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 CMD ["swoop-healthcheck"]

# The server shuts down gracefully (drains in-flight requests) on SIGTERM,
# which is Docker's default stop signal; stated so it is not changed by accident.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/swoop-server"]
