#!/usr/bin/env bash
# make wheel-check: camproj installs like a package.
#   1. pip wheel . (build isolation: scikit-build-core and pybind11 fetched by pip)
#   2. a fresh venv outside the source tree, the wheel installed into it with the
#      pinned versions of constraints.txt (no extras)
#   3. from outside the tree: python -m camproj --help; camproj detect --record on the
#      default scene (the simulator, a dependency); camproj detect --frames on that
#      recording; and README's "Use it from Python" example on it.
# Needs the Debian run-time libraries README lists (the build needs packages-debian.txt).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
work=${WHEEL_CHECK_DIR:-$(mktemp -d /tmp/camproj-wheel-check.XXXXXX)}
py=${PYTHON:-python3}
mkdir -p "$work"
[ -f /work/notes/ccache.env ] && source /work/notes/ccache.env  # shared compiler cache
t0=$(date +%s)
cd "$here"
nice "$here/.venv/bin/python" -m pip wheel -q --no-deps -w "$work/dist" \
  --config-settings=build-dir="$work/build" .
wheel=$(ls "$work"/dist/camproj-*.whl)
echo "built $(basename "$wheel") ($(du -h "$wheel" | cut -f1)) in $(( $(date +%s) - t0 )) s"
rm -rf "$work/venv"
"$py" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q -c "$here/constraints.txt" "$wheel"
echo "installed into $work/venv in $(( $(date +%s) - t0 )) s"
cd "$work"  # nothing of the source tree on the path
loc=$("$work/venv/bin/python" -c "import camproj, camproj._core; print(camproj.__file__)")
case "$loc" in "$work/venv/"*) ;; *) echo "camproj imported from $loc" >&2; exit 1 ;; esac
"$work/venv/bin/python" -m camproj --help > /dev/null
"$work/venv/bin/camproj" detect --depth-only --out "$work/scene" --record "$work/rec"
"$work/venv/bin/camproj" detect --frames "$work/rec" --out "$work/det"
test -s "$work/det/0000/detections.json"
sed -n '/^## Use it from Python/,/^## /p' "$here/README.md" \
  | sed -n '/^```python$/,/^```$/p' | sed '1d;$d' > "$work/example.py"
(cd "$work" && "$work/venv/bin/python" example.py)
echo "wheel-check passed in $(( $(date +%s) - t0 )) s ($work)"
