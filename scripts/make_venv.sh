#!/bin/sh
# Create (or refresh) one test column's venv with the versions pinned in requirements.txt.
#   scripts/make_venv.sh <python> <X.Y> <venv dir> <column name>
set -e
py="$1"; want="$2"; venv="$3"; col="$4"
if [ -z "$py" ]; then
    echo "error: no Python $want found for the $col column (looked on PATH, in pyenv, uv and the usual" >&2
    echo "  folders). Install it (pyenv install $want), point at it (make PY${want%%.*}${want#*.}=/path/to/python$want)," >&2
    echo "  or run the other column alone: make test-py311 / make test-py313." >&2
    exit 1
fi
got=$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
[ "$got" = "$want" ] || { echo "error: $py is Python $got, the $col column needs $want" >&2; exit 1; }
echo "creating $venv ($col) with $py"
"$py" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet -r requirements.txt
touch "$venv/.installed"
