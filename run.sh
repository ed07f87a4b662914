#!/usr/bin/env bash
# cable_vernier's entry point for a fresh checkout: sets up .venv/ inside the checkout
# (ROS 2 Jazzy wheels, the package in editable mode, test tools) and runs a job.
#   ./run.sh demo [ARGS]   set up, then run the main job (see README)
#   ./run.sh test [ARGS]   set up, then run the whole test suite (pytest ARGS)
#   ./run.sh test-under-load [ARGS]
#                          the same with busy background processes (LOAD_PROCESSES, default 2,
#                          at niceness LOAD_NICE, default 10): the suite must hold on a busy machine
#   ./run.sh bench         set up, then run every benchmark in bench/
#   ./run.sh setup         only set up
#   ./run.sh cli ARGS      set up, then run `cable-vernier ARGS`
# Every process started here that may use rclpy has ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST;
# as root, tests and the demo also run in a private network namespace with only loopback up.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
cd "$here"
venv="$here/.venv"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND="${MPLBACKEND:-Agg}"

find_python() {
  for py in "${PYTHON:-}" python3 python3.13 python3.12 python3.11; do
    [ -n "$py" ] || continue
    command -v "$py" >/dev/null 2>&1 || continue
    if "$py" -c 'import sys; sys.exit(not ((3, 11) <= sys.version_info[:2] <= (3, 13)))' \
        2>/dev/null; then
      echo "$py"; return 0
    fi
  done
  echo "run.sh: need Python 3.11, 3.12 or 3.13 for the ROS 2 Jazzy wheels" >&2
  return 1
}

setup() {
  local stamp="$venv/.installed"
  if [ -f "$stamp" ] && [ "$stamp" -nt setup.py ] && [ "$stamp" -nt requirements-ros.txt ] \
      && [ "$stamp" -nt requirements-dev.txt ]; then
    return 0
  fi
  local py
  py="$(find_python)"
  echo "run.sh: setting up $venv with $($py --version) ..." >&2
  [ -x "$venv/bin/python" ] || "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip \
    2> >(grep -v '^WARNING: Location' >&2)
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    -r requirements-ros.txt -r requirements-dev.txt -e '.[test]' \
    2> >(grep -v '^WARNING: Location' >&2)
  touch "$stamp"
  echo "run.sh: set up" >&2
}

# Run a command with DDS confined to this host (private network namespace when root).
confined() {
  if [ "$(id -u)" = 0 ] && [ -z "${CABLE_VERNIER_NETNS:-}" ] && unshare --net true 2>/dev/null
  then
    CABLE_VERNIER_NETNS=1 exec unshare --net -- bash -c 'ip link set lo up && exec "$@"' \
      run.sh "$@"
  fi
  exec "$@"
}

job="${1:-demo}"
[ $# -gt 0 ] && shift
case "$job" in
  setup) setup ;;
  demo)
    setup
    confined "$venv/bin/cable-vernier" demo "$@" ;;
  test)
    setup
    confined "$venv/bin/python" -m pytest "$@" ;;
  test-under-load)
    setup
    hogs=()
    for _ in $(seq "${LOAD_PROCESSES:-2}"); do
      nice -n "${LOAD_NICE:-10}" "$venv/bin/python" -c 'while True: pass' &
      hogs+=("$!")
    done
    trap 'kill "${hogs[@]}" 2>/dev/null' EXIT
    echo "run.sh: ${#hogs[@]} busy processes at niceness ${LOAD_NICE:-10}: ${hogs[*]}" >&2
    status=0
    ( confined "$venv/bin/python" -m pytest "$@" ) || status=$?
    exit "$status" ;;
  bench)
    setup
    confined "$venv/bin/python" bench/run_all.py "$@" ;;
  cli)
    setup
    confined "$venv/bin/cable-vernier" "$@" ;;
  *) echo "usage: ./run.sh demo|test|test-under-load|bench|setup|cli [ARGS]" >&2; exit 2 ;;
esac
