#!/usr/bin/env bash
# Makes sure the system OpenGL libraries that quadprobe's headless rendering uses are present.
# Installs them with apt-get when run as root on Debian/Ubuntu; otherwise prints the exact
# command to run and carries on (the NumPy engine and its tests need none of them).
set -u
# povray: the independent renderer that `quadprobe bench --study startup` and a test compare with;
# chromium: the browser the online sessions' tests drive (Playwright with the system's browser)
packages=(libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libosmesa6 xvfb xdotool povray chromium)
python=${PYTHON:-python3}
if ! command -v dpkg-query >/dev/null 2>&1; then
    echo "system-deps: not a Debian/Ubuntu system; install EGL, Mesa's DRI drivers and OSMesa yourself." >&2
    exit 0
fi
missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$p")
    fi
done
# Debian's python3 creates virtual environments only with python3-venv installed
if ! "$python" -c "import ensurepip, venv" >/dev/null 2>&1; then
    missing+=("python3-venv")
fi
[ ${#missing[@]} -eq 0 ] && exit 0
cmd="apt-get update && apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "system-deps: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
    echo "system-deps: missing ${missing[*]}; as root, run:" >&2
    echo "    sudo sh -c '$cmd'" >&2
fi
exit 0
