# carebridge on one cloud VM: Postgres, a migrate step, then each role in its own container.
#   POSTGRES_PASSWORD=... docker compose -f deploy/compose.yaml up -d      (or podman-compose)
# Put a TLS-terminating proxy in front of the portal, recognizer and relay ports
# (deploy/README.md). Where no registry is reachable (as in the tests), name local images:
# CAREBRIDGE_IMAGE (the Dockerfile's runtime stage) and POSTGRES_IMAGE (deploy/postgres).
# The published ports are CAREBRIDGE_*_PORT, on CAREBRIDGE_BIND (default: every address).
name: carebridge

x-carebridge: &carebridge
  image: ${CAREBRIDGE_IMAGE:-carebridge:latest}
  build:
    context: ..
    dockerfile: Dockerfile
  restart: unless-stopped
  environment: &carebridge-env
    CAREBRIDGE_DATABASE_URL: postgres://carebridge:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/carebridge
    # the roles start beside the migrate step and wait for the schema (no crash loop, and no
    # `depends_on` chain, which podman 4.3 cannot start)
    CAREBRIDGE_DATABASE_WAIT_S: "120"
    RUST_LOG: info

services:
  postgres:
    image: ${POSTGRES_IMAGE:-docker.io/library/postgres:15}
    restart: unless-stopped
    environment:
      POSTGRES_USER: carebridge
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
      POSTGRES_DB: carebridge
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "carebridge", "-d", "carebridge"]
      interval: 5s
      timeout: 3s
      retries: 20

  migrate:
    <<: *carebridge
    command: ["migrate"]
    restart: "no"
    depends_on:
      postgres:
        condition: service_healthy

  recognizer:
    <<: *carebridge
    command: ["serve", "--role", "recognizer"]
    ports: ["${CAREBRIDGE_BIND:-0.0.0.0}:${CAREBRIDGE_RECOGNIZER_PORT:-8081}:8080"]

  portal:
    <<: *carebridge
    command: ["serve", "--role", "portal"]
    ports: ["${CAREBRIDGE_BIND:-0.0.0.0}:${CAREBRIDGE_PORTAL_PORT:-8080}:8080"]

  # Route /v1/teleop/ here. More relays may run: a robot's lease is taken in the store.
  relay:
    <<: *carebridge
    command: ["serve", "--role", "relay"]
    ports: ["${CAREBRIDGE_BIND:-0.0.0.0}:${CAREBRIDGE_RELAY_PORT:-8082}:8080"]

  gateway:
    <<: *carebridge
    command: ["serve", "--role", "gateway"]
    ports: ["${CAREBRIDGE_BIND:-0.0.0.0}:${CAREBRIDGE_GATEWAY_PORT:-2222}:2222"]
    environment:
      <<: *carebridge-env
      # Tunnels listen on the internal network (not published); the relay dials gateway:PORT.
      CAREBRIDGE_GATEWAY__SSH__FORWARD_BIND: 0.0.0.0
      CAREBRIDGE_GATEWAY__SSH__FORWARD_HOST: gateway
    volumes:
      - gateway-keys:/var/lib/carebridge

volumes:
  pgdata:
  gateway-keys:
