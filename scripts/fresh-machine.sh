#!/usr/bin/env bash
# Runs the README's test command alone on a fresh clone in a fresh container (issue 14, point 1):
# Debian bookworm made from Debian's packages (no registry is needed), with only what a new
# machine of this kind has (gcc, git, Python 3.11 with pip, and Node.js 20 with npm and the
# Rust toolchain, both mounted read-only from the host: Debian's own Node.js is 18, which
# playwright-core refuses). No Postgres, no OpenSSH, no Chromium, no
# Python clients, no npm packages: the tests must provide them (crates/testkit). The recordings
# are mounted read-only at ../shared/data. The host's CA bundle is passed in (this machine reaches
# the registries through a proxy with its own CA, as any machine of this kind does). Prints the
# wall time of the test command. The container is privileged and on the host's network so that
# the tests' own containers (podman, installed by the tests) can run inside it and reach
# Debian's packages from their builds.
#
#   scripts/fresh-machine.sh     (the checkout's HEAD; needs root, podman, runc, mmdebstrap)
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
shared=$(cd "$repo/../shared" && pwd)
base=localhost/debian:bookworm-slim
image=localhost/carebridge-fresh-machine:latest
export CONTAINERS_CONF="$repo/tests/podman/containers.conf"   # runc, no default ulimits
podman() { command podman "$@"; }

if ! podman image exists "$base"; then
  echo "== making $base from Debian's packages"
  tar=$(mktemp /tmp/bookworm.XXXXXX.tar)
  mmdebstrap --variant=apt --include=ca-certificates bookworm "$tar"
  podman import "$tar" "$base"
  rm -f "$tar"
fi
echo "== the fresh machine's image"
podman build -t "$image" -f - "$(mktemp -d)" <<CONTAINERFILE
FROM $base
RUN apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      build-essential git curl python3 python3-pip xz-utils procps \
 && rm -rf /var/lib/apt/lists/*
CONTAINERFILE

src=$(mktemp -d /tmp/carebridge-fresh.XXXXXX)
git -C "$repo" bundle create "$src/repo.bundle" HEAD 2>/dev/null
echo "== cargo test --workspace --release on a fresh clone of $(git -C "$repo" rev-parse --short HEAD)"
start=$(date +%s)
set +e
podman run --rm --name carebridge-fresh-machine --privileged --network host \
  -v "$HOME/.rustup:/root/.rustup:ro" -v "$HOME/.cargo/bin:/opt/cargo-bin:ro" \
  -v /usr/bin/node:/usr/bin/node:ro -v /usr/lib/node_modules/npm:/usr/lib/node_modules/npm:ro \
  -v "$shared/data:/work/shared/data:ro" -v "$src:/bundle:ro" \
  -e RUSTUP_HOME=/root/.rustup -e CARGO_HOME=/root/.cargo -e PATH=/opt/cargo-bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
  -e CARGO_TERM_COLOR=never \
  -v /etc/ssl/certs/ca-certificates.crt:/etc/host-ca.crt:ro \
  -e CARGO_HTTP_CAINFO=/etc/host-ca.crt -e SSL_CERT_FILE=/etc/host-ca.crt -e PIP_CERT=/etc/host-ca.crt \
  -e NODE_EXTRA_CA_CERTS=/etc/host-ca.crt -e CURL_CA_BUNDLE=/etc/host-ca.crt -e GIT_SSL_CAINFO=/etc/host-ca.crt \
  "$image" bash -c '
    set -euo pipefail
    ln -s /usr/lib/node_modules/npm/bin/npm-cli.js /usr/local/bin/npm
    ln -s /usr/lib/node_modules/npm/bin/npx-cli.js /usr/local/bin/npx
    git clone -q /bundle/repo.bundle /work/main
    cd /work/main
    echo "fresh machine: $(git log --oneline -1)"
    for t in psql initdb ssh sshd chromium st; do command -v $t >/dev/null && echo "present before: $t"; done
    python3 -c "import roslibpy" 2>/dev/null && echo "present before: roslibpy"
    cmd=$(awk "/<!-- test-command -->/ { getline; getline; print; exit }" README.md)
    echo "running: $cmd"
    $cmd 2>&1 | tee /tmp/test.log
    awk "/^test result:/ { for (i = 1; i < NF; i++) { if (\$(i+1) == \"passed;\") p += \$i; if (\$(i+1) == \"failed;\") f += \$i } }
         END { printf \"%d passed, %d failed\n\", p, f }" /tmp/test.log
  '
rc=$?
set -e
end=$(date +%s)
rm -rf "$src"
echo "fresh machine: exit $rc, wall time $(( (end - start) / 60 )) min $(( (end - start) % 60 )) s"
exit $rc
