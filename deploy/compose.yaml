# carebridge on one cloud VM: Postgres, a migrate step, then each role in its own container.
#   POSTGRES_PASSWORD=... docker compose -f deploy/compose.yaml up -d
# Put a TLS-terminating proxy in front of the portal, recognizer and relay ports.
name: carebridge

x-carebridge: &carebridge
  image: carebridge:latest
  build:
    context: ..
    dockerfile: Dockerfile
  restart: unless-stopped
  environment:
    CAREBRIDGE_DATABASE_URL: postgres://carebridge:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/carebridge
    RUST_LOG: info
  depends_on:
    migrate:
      condition: service_completed_successfully

services:
  postgres:
    image: postgres:15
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
    ports: ["8081:8080"]

  portal:
    <<: *carebridge
    command: ["serve", "--role", "portal"]
    ports: ["8080:8080"]

  # Route /v1/teleop/ here (by robot, if you run more than one relay: the lease lives in it).
  relay:
    <<: *carebridge
    command: ["serve", "--role", "relay"]
    ports: ["8082:8080"]

  gateway:
    <<: *carebridge
    command: ["serve", "--role", "gateway"]
    ports: ["2222:2222"]
    environment:
      CAREBRIDGE_DATABASE_URL: postgres://carebridge:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/carebridge
      RUST_LOG: info
      # Tunnels listen on the internal network (not published); the relay dials gateway:PORT.
      CAREBRIDGE_GATEWAY__SSH__FORWARD_BIND: 0.0.0.0
      CAREBRIDGE_GATEWAY__SSH__FORWARD_HOST: gateway
    volumes:
      - gateway-keys:/var/lib/carebridge

volumes:
  pgdata:
  gateway-keys:
