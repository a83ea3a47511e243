# One image for every role: `carebridge serve --role recognizer|portal|relay|gateway`,
# `carebridge migrate`, `carebridge admin ...`. Build from the repository root:
#   docker build -t carebridge .
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
# The same binary `cargo build --release` makes: target/release/carebridge (the default models
# and the migrations are compiled into it).
RUN cargo build --release --locked -p carebridge

FROM debian:bookworm-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends ca-certificates curl \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --user-group --home-dir /var/lib/carebridge --create-home carebridge
COPY --from=build /src/target/release/carebridge /usr/local/bin/carebridge
USER carebridge
WORKDIR /var/lib/carebridge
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
