#!/usr/bin/env bash
# Idempotent set-up: YADE from Debian, and a pinned virtualenv for the analysis layer.
# Fast when everything is already there (one `command -v` and one hash comparison).
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi

need_apt=()
command -v yade >/dev/null 2>&1 || need_apt+=(yade)
# the tests open the demo's HTML report in a headless browser (tests/test_demo.py): `setup.sh test`
if [ "${1:-}" = "test" ]; then command -v chromium >/dev/null 2>&1 || need_apt+=(chromium); fi
/usr/bin/python3 -c "import ensurepip, venv" >/dev/null 2>&1 || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${need_apt[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q "${need_apt[@]}"
fi

stamp=.venv/.requirements.sha256
want=$(sha256sum requirements.txt | cut -d' ' -f1)
if [ -x .venv/bin/python ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  exit 0
fi
echo "setup: building .venv from requirements.txt"
rm -rf .venv
# Debian's interpreter, so the venv works on a fresh Debian machine without pyenv.
/usr/bin/python3 -m venv .venv
.venv/bin/pip install -q --upgrade pip==24.2 setuptools==75.1.0 wheel==0.44.0
.venv/bin/pip install -q -r requirements.txt
echo "$want" > "$stamp"
echo "setup: done"
