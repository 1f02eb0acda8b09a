#!/bin/sh
# Make sure the aarch64 cross toolchain and qemu-user are installed (Debian/Ubuntu), so that the
# aarch64 build of a gnc bundle can be compiled and its test driver run under qemu-aarch64.
#
#   scripts/ensure_cross_toolchain.sh          install what is missing (needs root + apt-get)
#   scripts/ensure_cross_toolchain.sh --check  only report
#
# Exit status: 0 when everything is present at the end, 1 when something is still missing (the
# message says what and why), 2 on a usage error. Called by `make` and `.ci/run`; the tests
# themselves never install anything (the cross tests fail when the tools are absent).
set -u

check_only=0
case "${1:-}" in
  "") ;;
  --check) check_only=1 ;;
  -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
  *) echo "usage: $0 [--check]" >&2; exit 2 ;;
esac

# package -> a file or command that proves it is installed
missing_packages() {
  missing=""
  command -v aarch64-linux-gnu-gcc >/dev/null 2>&1 || missing="$missing gcc-aarch64-linux-gnu"
  { [ -e /usr/aarch64-linux-gnu/include/stdio.h ] && [ -e /usr/aarch64-linux-gnu/lib/libc.so.6 ]; } \
    || missing="$missing libc6-dev-arm64-cross"
  command -v qemu-aarch64 >/dev/null 2>&1 || missing="$missing qemu-user"
  echo "$missing"
}

missing=$(missing_packages)
if [ -z "$missing" ]; then
  echo "cross toolchain: aarch64-linux-gnu-gcc, aarch64 libc and qemu-aarch64 are installed"
  exit 0
fi

echo "cross toolchain: missing Debian package(s):$missing"
if [ "$check_only" -eq 1 ]; then
  echo "cross toolchain: --check given, not installing; the aarch64 checks (pytest -m cross) cannot run"
  exit 1
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "cross toolchain: not root, so I could not install:$missing"
  echo "  run: sudo apt-get update && sudo apt-get install -y$missing"
  echo "  until then the aarch64 checks (pytest -m cross) cannot run"
  exit 1
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "cross toolchain: apt-get not found (not Debian/Ubuntu), so I could not install:$missing"
  echo "  install an aarch64-linux-gnu gcc, its glibc and qemu-user by hand"
  exit 1
fi

echo "cross toolchain: apt-get update && apt-get install -y$missing"
# shellcheck disable=SC2086  # word splitting of the package list is intended
if ! { DEBIAN_FRONTEND=noninteractive apt-get update -q \
       && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $missing; }; then
  echo "cross toolchain: apt-get failed; could not install:$missing"
  exit 1
fi

still=$(missing_packages)
if [ -n "$still" ]; then
  echo "cross toolchain: still missing after apt-get:$still"
  exit 1
fi
echo "cross toolchain: installed$missing"
exit 0
