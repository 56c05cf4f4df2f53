#!/usr/bin/env bash
# Install everything the harness needs (run as root in CI, or in a venv).
#
# 1. System packages for the CAN tests: user-mode-linux (a Linux kernel run as a
#    program, with vcan.ko/can.ko), kmod (insmod), can-utils (candump/cansend),
#    iproute2 (ip link), and gcc + libc6-dev, which build the small ptrace shim
#    wdpr_hil/testing/uml_vcan.py needs on CPUs with a large XSAVE area (AMX).
#    rt-tests gives cyclictest, which `wdpr-hil check-host` measures the host with.
#    Skipped quickly when they are already installed, so repeated runs are fast;
#    needs root (or sudo) otherwise.
# 2. The Python package itself with its test extras.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(user-mode-linux kmod can-utils iproute2 gcc libc6-dev chromium chromium-driver rt-tests)

# missing_apt_packages: print the APT_PACKAGES that dpkg does not list as installed.
missing_apt_packages() {
    local pkg
    for pkg in "${APT_PACKAGES[@]}"; do
        if ! dpkg-query -W -f='${Status}\n' "$pkg" 2>/dev/null | grep -q '^install ok installed$'; then
            echo "$pkg"
        fi
    done
}

# install_apt_packages: apt-get update + install of the missing packages (noninteractive).
install_apt_packages() {
    if ! command -v dpkg-query >/dev/null 2>&1 || ! command -v apt-get >/dev/null 2>&1; then
        echo "install.sh: no dpkg/apt-get here; install ${APT_PACKAGES[*]} by hand" >&2
        return 0
    fi
    local missing
    missing=$(missing_apt_packages)
    [ -z "$missing" ] && return 0
    local sudo=""
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null 2>&1; then
            sudo="sudo"
        else
            echo "install.sh: need root to apt-get install: $missing" >&2
            return 1
        fi
    fi
    echo "install.sh: apt-get install $(echo $missing)"
    export DEBIAN_FRONTEND=noninteractive
    $sudo apt-get update -qq
    # shellcheck disable=SC2086
    $sudo apt-get install -y -qq --no-install-recommends $missing >/dev/null
}

install_apt_packages
python3 -m pip install --quiet --upgrade pip
python3 -m pip install --quiet -e '.[test]'
