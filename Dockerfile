# One image for every role: `carebridge serve --role recognizer|portal|relay|gateway`,
# `carebridge migrate`, `carebridge admin ...`. Build from the repository root:
#   docker build -t carebridge .                      (compiles the binary in the build stage)
# Where no registry is reachable, or the binary is already built (CI does this; the runtime
# stage is the same one users get):
#   strip -o CTX/carebridge target/release/carebridge
#   podman build --format docker --build-arg BINARY_FROM=prebuilt \
#     --build-arg RUNTIME_IMAGE=localhost/debian:bookworm-slim -f Dockerfile CTX
# (deploy/README.md, "The image", makes that base image from Debian's packages.)
ARG RUST_IMAGE=docker.io/library/rust:1.95-bookworm
ARG RUNTIME_IMAGE=docker.io/library/debian:bookworm-slim
# Where the binary comes from: `build` (compiled below) or `prebuilt` (the file `carebridge` at
# the root of the build context).
ARG BINARY_FROM=build

FROM ${RUST_IMAGE} AS build
WORKDIR /src
COPY . .
# The same binary `cargo build --release` makes (the default models and the migrations are
# compiled into it), without its debug information.
RUN cargo build --release --locked -p carebridge \
 && objcopy --strip-debug target/release/carebridge /carebridge

FROM scratch AS prebuilt
COPY carebridge /carebridge

FROM ${BINARY_FROM} AS binary

FROM ${RUNTIME_IMAGE} AS runtime
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/* /var/log/apt/* /var/log/dpkg.log \
 && useradd --system --uid 10001 --user-group --home-dir /var/lib/carebridge --create-home carebridge
COPY --from=binary /carebridge /usr/local/bin/carebridge
USER 10001:10001
WORKDIR /var/lib/carebridge
# The embedded store (all roles in one process) and the gateway's host key live here: mount a
# volume on it. With separate roles the store is Postgres (CAREBRIDGE_DATABASE_URL).
VOLUME /var/lib/carebridge
ENV CAREBRIDGE_HTTP__LISTEN=0.0.0.0:8080 \
    CAREBRIDGE_GATEWAY__LISTEN=0.0.0.0:2222 \
    CAREBRIDGE_GATEWAY__HOST_KEY_PATH=/var/lib/carebridge/host_key \
    CAREBRIDGE_LOG__FORMAT=json
EXPOSE 8080 2222
# Every role answers /healthz on its HTTP listener (the gateway too, beside its SSH port).
HEALTHCHECK --interval=10s --timeout=3s --start-period=30s --retries=3 \
  CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
STOPSIGNAL SIGTERM
ENTRYPOINT ["carebridge"]
CMD ["serve"]
