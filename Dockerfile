# gaitd: the gait service in a container.
#
#   docker build -t gaitd .
#   docker run -p 8080:8080 -v gaitd-data:/data gaitd
#
# The SQLite database lives on the /data volume (`gaitd.db` in the working
# directory, the default); the binary runs as an unprivileged user. Every
# setting comes from the environment: GAITD_DB=postgres://... (or
# DATABASE_URL) puts the store on PostgreSQL, where several replicas share
# one job queue (compose.yaml runs three).

FROM rust:1-bookworm AS builder
WORKDIR /src
# Dependencies first, so that a source change does not rebuild them: the
# workspace's manifests with stub sources (the core's bench files are only
# read for its manifest's [[bench]] targets; a build of the binary does not
# compile them).
COPY Cargo.toml Cargo.lock ./
COPY crates/gaitd-core/Cargo.toml ./crates/gaitd-core/
COPY crates/gaitd-core/benches ./crates/gaitd-core/benches
RUN mkdir -p src crates/gaitd-core/src \
    && echo 'fn main() {}' > src/main.rs \
    && echo '' > src/lib.rs \
    && echo '' > crates/gaitd-core/src/lib.rs \
    && cargo build --release --locked --bin gaitd \
    && rm -rf src crates/gaitd-core/src
COPY src ./src
COPY crates/gaitd-core/src ./crates/gaitd-core/src
COPY migrations ./migrations
COPY openapi.yaml ./
# Make sure the real sources are newer than the stub build.
RUN touch src/main.rs src/lib.rs crates/gaitd-core/src/lib.rs \
    && cargo build --release --locked --bin gaitd \
    && strip target/release/gaitd

FROM debian:bookworm-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates tini \
    && rm -rf /var/lib/apt/lists/* \
    && groupadd --system --gid 10001 gaitd \
    && useradd --system --uid 10001 --gid gaitd --home-dir /data --shell /usr/sbin/nologin gaitd \
    && mkdir -p /data \
    && chown gaitd:gaitd /data
COPY --from=builder /src/target/release/gaitd /usr/local/bin/gaitd
USER gaitd
WORKDIR /data
VOLUME ["/data"]
EXPOSE 8080
ENV RUST_LOG=gaitd=info,tower_http=info
# The container listens on every interface: give it an API token so that
# only its holders may POST (start and cancel jobs; reads stay open), e.g.
#   docker run -e GAITD_API_TOKEN=$(openssl rand -hex 32) -p 8080:8080 gaitd
# Without one, gaitd prints a warning at start. Other settings:
# GAITD_DB, GAITD_REPLICA_ID, GAITD_LEASE_SECS, GAITD_JOBS, GAITD_MAX_PENDING_JOBS, GAITD_JOB_TIMEOUT,
# GAITD_REQUEST_TIMEOUT, GAITD_BODY_LIMIT, GAITD_HEADER_TIMEOUT,
# GAITD_MAX_CONNECTIONS, GAITD_JOB_RETENTION_HOURS, GAITD_POSTS_PER_MINUTE
# (see `gaitd serve --help`).
# tini forwards SIGTERM to gaitd, which shuts down gracefully.
ENTRYPOINT ["/usr/bin/tini", "--", "gaitd"]
CMD ["serve", "--addr", "0.0.0.0:8080"]
