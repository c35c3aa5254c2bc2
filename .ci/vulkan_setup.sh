#!/usr/bin/env bash
# Make sure SAPIEN can find a Vulkan render device.
# On Debian 12 as root with no usable device, install Mesa's lavapipe from bookworm-backports
# (Mesa >= 24.3 has VK_KHR_external_semaphore_fd, which SAPIEN needs). Elsewhere, print advice.
set -euo pipefail
PY=${PY:-.venv/bin/python}

probe() {
  "$PY" - <<'PYEOF' 2>/dev/null
import warnings
warnings.filterwarnings("ignore")
import sapien
sapien.Scene()
print("ok")
PYEOF
}

if [ "$(probe || true)" = "ok" ]; then
  echo "vulkan: SAPIEN found a render device"
  exit 0
fi

. /etc/os-release 2>/dev/null || true
if [ "${ID:-}" = "debian" ] && [ "${VERSION_CODENAME:-}" = "bookworm" ] && [ "$(id -u)" = "0" ]; then
  echo "vulkan: no render device; installing mesa-vulkan-drivers from bookworm-backports"
  src=/etc/apt/sources.list.d/bookworm-backports.sources
  if [ ! -f "$src" ]; then
    cat > "$src" <<'SRC'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
SRC
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
  if [ "$(probe || true)" = "ok" ]; then
    echo "vulkan: SAPIEN found a render device (lavapipe)"
    exit 0
  fi
  echo "vulkan: still no render device after installing Mesa from backports" >&2
  exit 1
fi

cat >&2 <<'MSG'
vulkan: SAPIEN found no Vulkan render device. Rendering (images, recordings, the render test) needs one.
  - With a GPU: install its Vulkan driver (e.g. NVIDIA's driver with libnvidia-gl, or mesa-vulkan-drivers).
  - On a CPU: install Mesa >= 24.3 (lavapipe), e.g. on Debian 12 `apt-get install -t bookworm-backports mesa-vulkan-drivers`.
Physics, kinematics and training run without it; render tests are skipped.
MSG
exit 0
