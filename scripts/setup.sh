#!/usr/bin/env bash
# One idempotent set-up step for the CCR workspace (what `make setup` runs):
#   1. .venv at the repository root (Python 3.11, else 3.12),
#   2. the pinned requirements (ROS 2 Jazzy wheels, numerics, tools),
#   3. ccr_msgs built with CMake and installed into the venv prefix, so that
#      `import ccr_msgs.msg` works from .venv/bin/python with no environment variables,
#   4. every ament_python package of src/ installed editable (console scripts in .venv/bin).
# Each step is skipped when the hash of its inputs matches the stamp left by its last
# successful run (stamps live in .venv/.ccr-stamps, so deleting .venv starts over).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMPS="$VENV/.ccr-stamps"
# ccr_model and ccr_common first: the others import them.
PY_PACKAGES=(ccr_model ccr_common ccr_controller ccr_sim ccr_vicon_bridge ccr_dynamixel_driver ccr_bringup)

# A guard variable of the ROS wheels' start-up hook, inherited from some other venv's
# Python, would stop this venv's interpreter from setting its own library path.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE

log() { printf '[setup] %s\n' "$*"; }
die() { printf '[setup] error: %s\n' "$*" >&2; exit 1; }

hash_files() {  # stable hash of the given files' names and contents
  local f
  for f in "$@"; do
    printf '%s\n' "${f#"$ROOT"/}"
    cat "$f"
  done | sha256sum | cut -d' ' -f1
}

pip_q() {  # quiet pip, minus this machine's noise about missing local index folders
  "$VPY" -m pip "$@" 2>&1 | { grep -v -E "^WARNING: Location '.*' is ignored: it is neither" || true; }
}

stamp_ok() { [[ -f "$STAMPS/$1" && "$(cat "$STAMPS/$1")" == "$2" ]]; }
stamp_set() { mkdir -p "$STAMPS" && printf '%s\n' "$2" > "$STAMPS/$1"; }

python_ok() {  # $1 runs and is CPython 3.11 or 3.12
  "$1" -c 'import sys; sys.exit(sys.version_info[:2] not in ((3, 11), (3, 12)))' 2>/dev/null
}

find_python() {
  local cand
  if [[ -n "${CCR_PYTHON:-}" ]]; then
    python_ok "$CCR_PYTHON" || die "CCR_PYTHON=$CCR_PYTHON is not Python 3.11/3.12"
    echo "$CCR_PYTHON"; return
  fi
  for cand in python3.11 python3.12; do
    if command -v "$cand" >/dev/null && python_ok "$cand"; then echo "$cand"; return; fi
  done
  # pyenv installs that are not the active version (its shims refuse to run them)
  for cand in "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.11*/bin/python3.11 \
              "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.12*/bin/python3.12; do
    if [[ -x "$cand" ]] && python_ok "$cand"; then echo "$cand"; return; fi
  done
  die "need python3.11 or python3.12 (set CCR_PYTHON to one)"
}

cd "$ROOT"
t0=$SECONDS

# Several `make test` runs in one tree (team members, editors) must not pip-install into
# the same venv at once: serialise the whole set-up on a lock beside .venv.
if [[ -z "${CCR_SETUP_LOCKED:-}" ]] && command -v flock >/dev/null; then
  export CCR_SETUP_LOCKED=1
  exec flock "$ROOT/.setup.lock" bash "${BASH_SOURCE[0]}" "$@"
fi

# --- 1. virtual environment -------------------------------------------------------
if [[ -x "$VENV/bin/python" ]] && python_ok "$VENV/bin/python"; then
  :
else
  [[ -e "$VENV" ]] && { log "removing unusable $VENV"; rm -rf "$VENV"; }
  py="$(find_python)"
  log "creating .venv with $("$py" -V 2>&1)"
  "$py" -m venv "$VENV"
fi
VPY="$VENV/bin/python"
pyver="$("$VPY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"

# --- 2. pinned requirements -------------------------------------------------------
req_hash="$(hash_files "$ROOT/requirements.txt")-py$pyver"
if ! stamp_ok requirements "$req_hash"; then
  log "installing requirements.txt"
  # pip and setuptools first, at their pins, so the rest installs with the pinned tools.
  # shellcheck disable=SC2046
  pip_q install -q $(grep -E '^(pip|setuptools)==' requirements.txt)
  pip_q install -q -r requirements.txt
  stamp_set requirements "$req_hash"
  log "  requirements done ($((SECONDS - t0)) s so far)"
  rm -f "$STAMPS/ccr_msgs"  # new ROS wheels: rebuild the interfaces against them
fi

# --- 3. ccr_msgs into the venv prefix ----------------------------------------------
mapfile -t msg_files < <(find "$ROOT/src/ccr_msgs" -type f \
  \( -name '*.msg' -o -name '*.srv' -o -name '*.action' -o -name CMakeLists.txt \
     -o -name package.xml \) | LC_ALL=C sort)
msgs_hash="$(hash_files "${msg_files[@]}" "$ROOT/scripts/setup.sh")-$req_hash"
if ! stamp_ok ccr_msgs "$msgs_hash"; then
  log "building ccr_msgs into .venv"
  build="$VENV/build/ccr_msgs"
  mkdir -p "$VENV/build"
  # VIRTUAL_ENV + PATH make CMake's FindPython and the rosidl generators use the venv;
  # the ament index (typesupport discovery) and find_package look in the venv only, even
  # when the caller's shell has a ROS install sourced.
  (
    export VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH" AMENT_PREFIX_PATH="$VENV" \
      CMAKE_PREFIX_PATH="$VENV"
    cmake -S src/ccr_msgs -B "$build" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
      -DCMAKE_INSTALL_PREFIX="$VENV" -DCMAKE_PREFIX_PATH="$VENV" \
      -DPython3_EXECUTABLE="$VPY" > "$build.configure.log" 2>&1 \
      || { tail -n 60 "$build.configure.log" >&2; exit 1; }
    cmake --build "$build" -j "$(nproc)" > "$build.build.log" 2>&1 \
      || { tail -n 60 "$build.build.log" >&2; exit 1; }
    cmake --install "$build" > "$build.install.log" 2>&1 \
      || { tail -n 30 "$build.install.log" >&2; exit 1; }
  ) || die "ccr_msgs build failed (logs: $VENV/build/ccr_msgs.*.log)"
  stamp_set ccr_msgs "$msgs_hash"
  log "  ccr_msgs done ($((SECONDS - t0)) s so far)"
fi

# --- 4. ament_python packages, editable ---------------------------------------------
todo=()
for pkg in "${PY_PACKAGES[@]}"; do
  d="$ROOT/src/$pkg"
  [[ -f "$d/setup.py" ]] || die "missing $d/setup.py"
  h="$(hash_files "$d/setup.py" "$d/setup.cfg" "$d/package.xml")-$req_hash-$ROOT"
  stamp_ok "pkg-$pkg" "$h" || todo+=("$pkg")
done
if ((${#todo[@]})); then
  log "installing (editable): ${todo[*]}"
  args=()
  for pkg in "${todo[@]}"; do args+=(-e "src/$pkg"); done
  # No build isolation: use the pinned setuptools of the venv, offline and fast.
  # (PYTHONWARNINGS silences setuptools' generic "editable installation" banner.)
  PYTHONWARNINGS=ignore pip_q install -q --no-deps --no-build-isolation "${args[@]}"
  for pkg in "${todo[@]}"; do
    d="$ROOT/src/$pkg"
    stamp_set "pkg-$pkg" "$(hash_files "$d/setup.py" "$d/setup.cfg" "$d/package.xml")-$req_hash-$ROOT"
  done
fi

# --- check -------------------------------------------------------------------------
"$VPY" -c 'import rclpy, ccr_msgs.msg, ccr_model' \
  || die "the venv does not import rclpy/ccr_msgs/ccr_model; delete .venv and rerun"

# --- compiled kernels ---------------------------------------------------------------
# numba compiles on first use and caches on disk (keyed by each source file); compiling here
# means no node spends its first start (about a minute on 2 cores) compiling after "ready".
mapfile -t py_files < <(find "$ROOT/src" -name '*.py' -not -path '*/test/*' | LC_ALL=C sort)
kernels_hash="$(hash_files "${py_files[@]}" "$ROOT/scripts/warm_up.py")-$req_hash"
# the modules that define kernels (scripts/kernel_sources.py): when one changes, the whole
# cache goes (numba keys an entry on its own file only, so a kernel inlining a changed kernel
# of another file would load stale code; conftest.py refuses a test run against such a cache);
# any other change only re-runs warm_up.py, for call signatures it has not compiled yet
cache_hash="$("$VPY" "$ROOT/scripts/kernel_sources.py" "$ROOT")-$req_hash" \
  || die "hashing the kernel sources failed (scripts/kernel_sources.py)"
warm=0
stamp_ok kernels "$kernels_hash" || warm=1
if ! stamp_ok kernel-sources "$cache_hash"; then
  find "$ROOT/src" -path '*/__pycache__/*' \( -name '*.nbi' -o -name '*.nbc' \) -delete
  warm=1  # an emptied cache is always refilled here, never by a node after "ready"
fi
if [ "$warm" = 1 ]; then
  log "compiling the numba kernels (first time: about two minutes)"
  "$VPY" "$ROOT/scripts/warm_up.py" || die "compiling the kernels failed (scripts/warm_up.py)"
  stamp_set kernel-sources "$cache_hash"
  stamp_set kernels "$kernels_hash"
fi
log "ready ($((SECONDS - t0)) s): $VPY ($pyver)"
