#!/usr/bin/env bash
# Installs everything ge_drake needs on a fresh Debian/Ubuntu machine with Python 3.11:
# Mesa's EGL libraries (VTK renders the camera headless through them), the CPU build of
# torch 2.13.0 (installed first so that the project's torch range installs nothing more),
# Debian's Chromium for the recording screenshot test, then the project itself (editable, so that
# models/ is found beside the package) with its test
# tools and the cluster extra (Ray: the tests check that it gives the same samples as the local pool).
set -euo pipefail
cd "$(dirname "$0")/.."

need_debs=()
for lib in libEGL.so.1 libEGL_mesa.so.0 libGL.so.1; do
  ldconfig -p | grep -q "$lib" || need_debs+=("$lib")
done
if [ ${#need_debs[@]} -gt 0 ]; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libglx-mesa0 libgbm1 >/dev/null
  else
    echo "install.sh: missing ${need_debs[*]} and no apt-get; install Mesa's EGL libraries" >&2
    exit 1
  fi
fi

# Debian's Chromium renders Meshcat recordings headless for tests/test_recording.py, which skips
# without it: a failed install here is said, not fatal.
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  { $SUDO apt-get update -qq && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      --no-install-recommends chromium >/dev/null; } \
    || echo "install.sh: Debian's chromium did not install; the recording screenshot test will skip" >&2
fi

PY=${PYTHON:-python3}
"$PY" -m pip install -q --disable-pip-version-check --root-user-action=ignore "torch==2.13.0"
"$PY" -m pip install -q --disable-pip-version-check --root-user-action=ignore -e ".[test,cluster]"
