#!/usr/bin/env bash
# One idempotent set-up for a fresh Debian 12 machine: system packages (as root, apt-get) and the
# project's virtual environment in .venv. A second call skips everything already there (seconds).
set -euo pipefail
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"

# Debian packages the stack needs: the real OpenFOAM and LIGGGHTS, OpenMPI, Mesa EGL for off-screen
# rendering, and what a bare Debian needs to build a venv.
system_packages=(openfoam liggghts libliggghts-dev openmpi-bin
                 libegl1 libegl-mesa0 libgl1-mesa-dri
                 python3 python3-venv python3-dev build-essential)

missing=()
for package in "${system_packages[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" \
        || missing+=("$package")
done
# A python3 that is not Debian's (pyenv, say) still serves if it can make a venv.
if command -v python3 >/dev/null && python3 -c 'import venv, ensurepip' 2>/dev/null; then
    filtered=()
    for package in "${missing[@]}"; do
        case "$package" in python3|python3-venv|python3-dev|build-essential) ;; *) filtered+=("$package");; esac
    done
    missing=("${filtered[@]+"${filtered[@]}"}")
fi
if [ "${#missing[@]}" -gt 0 ]; then
    echo "[setup] installing Debian packages: ${missing[*]}"
    if [ "$(id -u)" -ne 0 ]; then
        echo "[setup] error: installing system packages needs root (apt-get); run as root" >&2
        exit 1
    fi
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# Python virtual environment with the project installed (editable), rebuilt only when
# pyproject.toml changes.
venv="$top/.venv"
stamp="$venv/.pyproject.sha256"
want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    echo "[setup] creating the virtual environment in .venv"
    [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
    "$venv/bin/python" -m pip install -q --upgrade pip
    "$venv/bin/python" -m pip install -q -e "$top"
    echo "$want" > "$stamp"
fi
# LAMMPS (PyPI) in its own venv: see tools/requirements-lammps.txt.
lammps_venv="$top/.venv-lammps"
lammps_stamp="$lammps_venv/.requirements.sha256"
lammps_want="$(sha256sum tools/requirements-lammps.txt | cut -d' ' -f1)"
if [ ! -x "$lammps_venv/bin/python" ] || [ "$(cat "$lammps_stamp" 2>/dev/null)" != "$lammps_want" ]; then
    echo "[setup] creating the LAMMPS virtual environment in .venv-lammps"
    [ -x "$lammps_venv/bin/python" ] || python3 -m venv "$lammps_venv"
    "$lammps_venv/bin/python" -m pip install -q --upgrade pip
    "$lammps_venv/bin/python" -m pip install -q -r tools/requirements-lammps.txt
    echo "$lammps_want" > "$lammps_stamp"
fi
echo "[setup] ready: $("$venv/bin/python" --version), OpenFOAM $(ls /usr/share/openfoam 2>/dev/null | head -0; dpkg-query -W -f='${Version}' openfoam 2>/dev/null), LIGGGHTS $(dpkg-query -W -f='${Version}' liggghts 2>/dev/null)"
