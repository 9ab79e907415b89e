#!/usr/bin/env bash
# One idempotent set-up for a fresh Debian 12 machine: system packages (as root, apt-get) and the
# project's virtual environment in .venv. A second call skips everything already there (seconds).
set -euo pipefail
top="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$top"

# Debian packages the stack needs: the real OpenFOAM and LIGGGHTS, OpenMPI, Mesa EGL for off-screen
# rendering, g++ and OpenMPI's headers for the LIGGGHTS callback shim (liggghts/callback.py),
# Chromium for the report's browser test (tests/stages/test_report.py: headless, no network), and
# what a bare Debian needs to build a venv.
system_packages=(openfoam liggghts libliggghts-dev openmpi-bin libopenmpi-dev g++
                 libegl1 libegl-mesa0 libgl1-mesa-dri chromium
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

# ensure_venv FOLDER SPEC-FILE PIP-ARGUMENTS...: a virtual environment in FOLDER with the
# packages PIP-ARGUMENTS install, rebuilt only when SPEC-FILE (what defines them) changes.
ensure_venv() {
    local folder="$1" spec="$2"
    shift 2
    local stamp="$folder/.spec.sha256" want
    want="$(sha256sum "$spec" | cut -d' ' -f1)"
    if [ ! -x "$folder/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        echo "[setup] creating the virtual environment in $(basename "$folder")"
        [ -x "$folder/bin/python" ] || python3 -m venv "$folder"
        "$folder/bin/python" -m pip install -q --upgrade pip
        "$folder/bin/python" -m pip install -q "$@"
        echo "$want" > "$stamp"
    fi
}

# The project, editable, with its dependencies from pyproject.toml.
venv="$top/.venv"
ensure_venv "$venv" pyproject.toml -e "$top"
# LAMMPS (PyPI) in its own venv, for the Lees-Edwards engine: see tools/requirements-lammps.txt.
ensure_venv "$top/.venv-lammps" tools/requirements-lammps.txt -r tools/requirements-lammps.txt
# The C++ shim through which LIGGGHTS calls the coupling inside one run (about 1 s, once).
"$venv/bin/python" -m liggghts.callback >/dev/null
echo "[setup] ready: $("$venv/bin/python" --version), OpenFOAM $(dpkg-query -W -f='${Version}' openfoam 2>/dev/null), LIGGGHTS $(dpkg-query -W -f='${Version}' liggghts 2>/dev/null)"
