#!/usr/bin/env bash
# Bench of the T-S observer design (4-13) against CVXPY + Clarabel (see README.md).
#
#   bash design/bench/run.sh [model.toml | synthetic] [bench options…]
#
# Creates design/bench/.venv (python3 -m venv) if missing, installs the pinned requirements
# when they are not already there, then runs the Rust bench (release), which calls
# cvxpy_4_13.py through the venv's python on the data it exports.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$here/.venv"
req="$here/requirements.txt"

if [[ ! -x "$venv/bin/python" ]]; then
    echo "run.sh: creating $venv" >&2
    python3 -m venv "$venv"
fi
# Install only when a pinned requirement is missing or at another version.
if ! "$venv/bin/python" - "$req" <<'PY'
import sys
from importlib.metadata import version, PackageNotFoundError
ok = True
for line in open(sys.argv[1], encoding="utf-8"):
    line = line.split("#")[0].strip()
    if not line:
        continue
    name, want = line.split("==")
    try:
        ok &= version(name) == want
    except PackageNotFoundError:
        ok = False
sys.exit(0 if ok else 1)
PY
then
    echo "run.sh: installing $req into $venv" >&2
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req"
fi

model="${1:-}"
if [[ $# -gt 0 ]]; then shift; fi
if [[ -n "$model" && "$model" != synthetic && "$model" != /* ]]; then
    # Relative paths are taken from the caller's directory.
    model="$(cd "$(dirname "$model")" && pwd)/$(basename "$model")"
fi
cd "$root"
exec cargo bench -p fdid-design --bench ts_design -- ${model:+"$model"} "$@"
