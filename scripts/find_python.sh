#!/bin/sh
# Print the path of a working Python X.Y interpreter, or nothing (exit 1).
#   scripts/find_python.sh 3.13
# Tries pythonX.Y on PATH (a pyenv shim counts only if it runs), then pyenv's versions, uv's
# managed Pythons and the usual install folders; every candidate must report the version asked.
want="$1"
[ -n "$want" ] || { echo "usage: $0 X.Y" >&2; exit 2; }
ok() { [ -x "$1" ] && [ "$("$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)" = "$want" ]; }
for c in "python$want" "$(command -v "python$want" 2>/dev/null)"; do
    p=$(command -v "$c" 2>/dev/null) || continue
    if ok "$p"; then echo "$p"; exit 0; fi
done
root=$(pyenv root 2>/dev/null || echo "${PYENV_ROOT:-$HOME/.pyenv}")
for p in $(ls -d "$root"/versions/"$want"*/bin/python"$want" 2>/dev/null | sort -rV) \
         $(uv python find "$want" 2>/dev/null) \
         /usr/local/bin/python"$want" /usr/bin/python"$want" /opt/homebrew/bin/python"$want" \
         /Library/Frameworks/Python.framework/Versions/"$want"/bin/python"$want"; do
    if ok "$p"; then echo "$p"; exit 0; fi
done
exit 1
