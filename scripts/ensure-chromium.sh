#!/usr/bin/env bash
# The browser tests drive Debian's Chromium (Playwright's own browser download is
# not reachable here), so install it from the distribution when it is missing.
set -euo pipefail
if command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ]; then
  exit 0
fi
echo "ozmimic: installing Debian's chromium for the browser tests" >&2
if [ "$(id -u)" = "0" ]; then
  SUDO=""
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
  SUDO="sudo -n"
else
  echo "ozmimic: chromium is missing and this user cannot install packages;" >&2
  echo "         run 'sudo apt-get install -y chromium' once, then 'make test' again." >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq chromium >/dev/null
