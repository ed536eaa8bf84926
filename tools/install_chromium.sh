#!/bin/sh
# Headless Chromium for the report tests (tests/report/test_report_browser.py): Debian's
# `chromium` package, installed with apt-get where it is missing (CI runs as root).
set -e
if command -v chromium >/dev/null 2>&1; then
    exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
else
    SUDO=""
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_chromium.sh: no chromium and no apt-get: install Chromium by hand for the report tests" >&2
    exit 1
fi
$SUDO apt-get update
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends chromium
