#!/usr/bin/env bash
# Set up swarm-inspect on this machine, idempotently:
#   1. a Python 3.11 virtual environment in .venv from the pinned requirements.txt,
#   2. the fixes the ROS 2 wheels need (docs/environment.md),
#   3. the project's `ros2` front end, only where no real `ros2` is on PATH,
#   4. the colcon workspace (install/), rebuilt only when a package's build inputs changed.
#   5. Debian's chromium (for the dashboard's browser tests), with apt-get when it is missing
#      and this runs as root; otherwise one line says how to get it.
# Run again with nothing changed, it takes a few seconds. Then: source scripts/env.sh
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV="$ROOT/.venv"
PY="${PYTHON:-python3.11}"

fail() { echo "setup: $*" >&2; exit 1; }
say() { [ -n "${SETUP_QUIET:-}" ] || echo "setup: $*"; }

command -v "$PY" >/dev/null 2>&1 \
  || fail "Python 3.11 not found (tried '$PY'): install python3.11 with venv support, or set PYTHON=/path/to/python3.11"
"$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
  || fail "'$PY' is Python $("$PY" -c 'import platform; print(platform.python_version())'), the ROS 2 Jazzy wheels need 3.11: set PYTHON=/path/to/python3.11"
command -v cmake >/dev/null 2>&1 || fail "cmake not found: install cmake >= 3.16 (apt-get install cmake)"
command -v g++ >/dev/null 2>&1 || command -v c++ >/dev/null 2>&1 \
  || fail "no C++ compiler found: install g++ (apt-get install g++ make)"
command -v make >/dev/null 2>&1 || fail "make not found: install make (apt-get install make)"

# 1. virtual environment, reinstalled only when requirements.txt changed
if [ ! -x "$VENV/bin/python" ]; then
  say "creating $VENV"
  "$PY" -m venv "$VENV"
fi
req_stamp="$VENV/.swarm-requirements.sha256"
req_hash=$(sha256sum "$ROOT/requirements.txt" | cut -d' ' -f1)
if [ "$(cat "$req_stamp" 2>/dev/null)" != "$req_hash" ]; then
  say "installing pinned requirements (about a minute on a fresh machine)"
  # (this machine kind's pip.conf names extra local indexes that may not exist: their
  #  "Location ... is ignored" warnings are noise and are filtered out)
  "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -r "$ROOT/requirements.txt" \
    2> >(grep -v "is ignored: it is neither a file nor a directory" >&2)
  echo "$req_hash" > "$req_stamp"
fi

# 2. the *_msgs wheels' CMake exports name the wheel builder's Python include dirs; point them
#    at this interpreter's (idempotent: only files that still name /opt/python are rewritten)
py_inc=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
np_inc=$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
for f in $(grep -l '/opt/python/cp311-cp311' "$VENV"/share/*/cmake/*Export*.cmake 2>/dev/null || true); do
  sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" \
         -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g" "$f"
done

# 3. the ros2 front end, unless a real ros2 is on PATH (ours is recognised by its marker line)
real_ros2=""
IFS=: read -ra path_dirs <<< "$PATH"
for d in "${path_dirs[@]}"; do
  if [ -x "$d/ros2" ] && [ "$d" != "$VENV/bin" ] && ! grep -q 'swarm-inspect ros2 front end' "$d/ros2" 2>/dev/null; then
    real_ros2="$d/ros2"; break
  fi
done
if [ -n "$real_ros2" ]; then
  say "a real ros2 is on PATH ($real_ros2): not installing the front end"
  rm -f "$VENV/bin/ros2"
else
  cat > "$VENV/bin/ros2.new" <<WRAP
#!/usr/bin/env bash
# swarm-inspect ros2 front end (a stand-in for ros2cli; see tools/ros2cli/main.py)
PYTHONPATH="$ROOT/tools\${PYTHONPATH:+:\$PYTHONPATH}" exec "$VENV/bin/python" -m ros2cli "\$@"
WRAP
  chmod +x "$VENV/bin/ros2.new"
  mv "$VENV/bin/ros2.new" "$VENV/bin/ros2"
fi

# 4. colcon workspace: python sources are symlinked, so only build inputs (package manifests,
#    interfaces, the list of files) trigger a rebuild
build_stamp="$ROOT/install/.swarm-build.sha256"
build_hash=$(cd "$ROOT" && {
  find src -type f \( -name package.xml -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt \
       -o -name '*.msg' -o -path '*/resource/*' \) -print0 | sort -z | xargs -0 sha256sum
  find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' | sort
  echo "$req_hash"
} | sha256sum | cut -d' ' -f1)
if [ "$(cat "$build_stamp" 2>/dev/null)" != "$build_hash" ]; then
  say "building the workspace with colcon"
  (
    cd "$ROOT"
    export AMENT_PREFIX_PATH="$VENV"
    export PATH="$VENV/bin:$PATH"
    export VIRTUAL_ENV="$VENV"
    unset CMAKE_PREFIX_PATH COLCON_PREFIX_PATH
    log="$ROOT/log/setup-build.log"; mkdir -p "$ROOT/log"
    if ! "$VENV/bin/colcon" build --symlink-install --base-paths src \
        --event-handlers console_start_end- console_stderr+ \
        --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$VENV/bin/python" \
        -DCMAKE_BUILD_TYPE=Release > "$log" 2>&1; then
      tail -n 40 "$log" >&2
      fail "colcon build failed; full log: $log"
    fi
  )
  echo "$build_hash" > "$build_stamp"
fi
# 5. a headless browser for the dashboard's system tests (tests/test_dashboard.py)
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    say "installing chromium with apt-get (the dashboard's browser tests use it)"
    mkdir -p "$ROOT/log"
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium \
      > "$ROOT/log/setup-chromium.log" 2>&1 \
      || { apt-get update > /dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive \
           apt-get install -y --no-install-recommends chromium >> "$ROOT/log/setup-chromium.log" 2>&1; } \
      || echo "setup: chromium could not be installed (see log/setup-chromium.log): the dashboard's browser tests will fail until it is" >&2
  else
    echo "setup: chromium not found: the dashboard's browser tests need it (apt-get install chromium, as root)" >&2
  fi
fi
say "ready: source scripts/env.sh"
