# swell-server image. Build from the repository root:
#   docker build -f docker/Dockerfile -t swell-server .
# Stage 1 builds the release binary (with the Agones feature: it only talks to the SDK
# sidecar when one is there); stage 2 is a slim runtime with the binary and the scenes.
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p swell-server --features agones \
 && cp target/release/swell-server /swell-server

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --home /data swell && mkdir -p /data && chown swell /data
COPY --from=build /swell-server /usr/local/bin/swell-server
COPY scenes /opt/swell/scenes
USER swell
WORKDIR /data
# Game (QUIC, clients), grid link (QUIC, other cells), health (HTTP GET /healthz).
EXPOSE 4433/udp 5433/udp 8080/tcp
ENV SWELL_BIND=0.0.0.0:4433 \
    SWELL_LINK_BIND=0.0.0.0:5433 \
    SWELL_HEALTH_PORT=8080 \
    SWELL_DATA_DIR=/data \
    SWELL_GRACE_S=10
VOLUME /data
# SIGTERM drains (health turns 503, clients are told, ships are committed) within SWELL_GRACE_S.
STOPSIGNAL SIGTERM
ENTRYPOINT ["swell-server"]
CMD ["--scene", "/opt/swell/scenes/open_ocean.toml"]
