#!/usr/bin/env bash
# Installs Google Research Football 2.10.2 (no wheel on PyPI: it builds its C++ engine from source).
# Debian/Ubuntu: build dependencies from apt, then the Python build prerequisites, then gfootball without
# build isolation (its setup.py imports psutil). pip caches the built wheel: a second run takes seconds,
# a fresh machine needs about 10-15 minutes. Usage: scripts/install_football.sh
set -euo pipefail
cd "$(dirname "$0")/.."
constraints=(-c constraints.txt)  # gfootball 2.10.2, gym 0.25.2 (newer gym breaks gfootball's wrappers)
if command -v apt-get >/dev/null; then
    sudo_=""
    [ "$(id -u)" -ne 0 ] && sudo_="sudo"
    $sudo_ apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y -qq git cmake build-essential libgl1-mesa-dev \
        libsdl2-dev libsdl2-image-dev libsdl2-ttf-dev libsdl2-gfx-dev libboost-all-dev libdirectfb-dev \
        libst-dev mesa-utils xvfb >/dev/null
fi
pip install "${constraints[@]}" setuptools wheel psutil six gym gym-notices
pip install "${constraints[@]}" --no-build-isolation gfootball
pip install "${constraints[@]}" -e ".[football]"
python -c "import gfootball.env"
