#!/usr/bin/env bash
# Start or stop a SITL autopilot, from the project's prebuilt bundles or from your own build.
#   sitl/sitl.sh px4|ardupilot start [-w] WORKDIR   start it in the background; WORKDIR holds its parameters,
#                                                   mission store and log (a new WORKDIR is a fresh vehicle;
#                                                   -w also wipes ArduPilot's EEPROM). Prints the PID.
#   sitl/sitl.sh px4|ardupilot stop WORKDIR         stop the one started with that WORKDIR (by its PID)
# Where the autopilot comes from (a folder with the bundles' start.sh/stop.sh interface):
#   UAVGSO_PX4_SITL / UAVGSO_ARDUPILOT_SITL   your own folder (e.g. a wrapper around your PX4 or ArduPilot build)
#   otherwise the bundle px4-sitl-sih-x86_64.tar.xz / ardupilot-copter-sitl-x86_64.tar.xz in UAVGSO_SITL_BUNDLES
#   (default: ../shared/sitl beside the clone), unpacked once into UAVGSO_SITL_CACHE (default
#   ${TMPDIR:-/tmp}/uavgso-sitl-$UID).
# The ports are fixed (PX4 sends to udp 127.0.0.1:14550 and :14540, ArduPilot serves tcp 127.0.0.1:5760 and
# :5762), so one autopilot of a kind runs at a time: start waits for the lock /tmp/uavgso-sitl-KIND.lock,
# (at most UAVGSO_SITL_LOCK_WAIT_S, default 1800 s), and the running autopilot holds it (inherited
# descriptor) until it exits.
# Home: PX4_HOME_LAT / PX4_HOME_LON / PX4_HOME_ALT (PX4), HOME_LOC=lat,lon,alt,heading (ArduPilot).
set -euo pipefail
usage() { echo "usage: $0 px4|ardupilot start [-w] WORKDIR | stop WORKDIR" >&2; exit 2; }
[ $# -ge 3 ] || usage
kind=$1 action=$2
shift 2
case "$kind" in
  px4) bundle=px4-sitl-sih-x86_64.tar.xz; folder=px4-sitl; own=${UAVGSO_PX4_SITL:-} ;;
  ardupilot) bundle=ardupilot-copter-sitl-x86_64.tar.xz; folder=ardupilot-sitl; own=${UAVGSO_ARDUPILOT_SITL:-} ;;
  *) usage ;;
esac
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# The folder with start.sh/stop.sh: the user's own, or the bundle unpacked (once) into the cache.
autopilot_dir() {
  if [ -n "$own" ]; then
    [ -x "$own/start.sh" ] && [ -x "$own/stop.sh" ] || { echo "$own has no executable start.sh and stop.sh" >&2; exit 2; }
    echo "$own"; return
  fi
  local bundles=${UAVGSO_SITL_BUNDLES:-$root/../shared/sitl}
  local cache=${UAVGSO_SITL_CACHE:-${TMPDIR:-/tmp}/uavgso-sitl-$UID}
  [ -f "$bundles/$bundle" ] || { echo "no $bundle in $bundles (set UAVGSO_SITL_BUNDLES, or UAVGSO_${kind^^}_SITL to your own build)" >&2; exit 2; }
  if [ ! -x "$cache/$folder/start.sh" ]; then
    mkdir -p "$cache"
    local tmp; tmp="$(mktemp -d "$cache/unpack.XXXXXX")"
    tar -xJf "$bundles/$bundle" -C "$tmp"
    mv -T "$tmp/$folder" "$cache/$folder" 2>/dev/null || true  # another unpack may have won the race
    rm -rf "$tmp"
  fi
  echo "$cache/$folder"
}

case "$action" in
  start)
    wipe=()
    if [ "${1:-}" = "-w" ]; then wipe=(-w); shift; fi
    [ $# -eq 1 ] || usage
    [ "$kind" = ardupilot ] || [ ${#wipe[@]} -eq 0 ] || { echo "-w is for ArduPilot (a new WORKDIR is a fresh PX4)" >&2; exit 2; }
    dir="$(autopilot_dir)"
    mkdir -p "$1"
    work="$(cd "$1" && pwd)"
    lock=/tmp/uavgso-sitl-$kind.lock
    exec 9>>"$lock"
    if ! flock -n 9; then
      echo "waiting for $lock (another $kind SITL is running)" >&2
      flock -w "${UAVGSO_SITL_LOCK_WAIT_S:-1800}" 9 || { echo "$lock still held after ${UAVGSO_SITL_LOCK_WAIT_S:-1800} s" >&2; exit 1; }
    fi
    echo "$dir" > "$work/uavgso-sitl-dir"
    "$dir/start.sh" "${wipe[@]}" "$work"  # the autopilot inherits descriptor 9, and with it the lock
    ;;
  stop)
    [ $# -eq 1 ] || usage
    dir="$(cat "$1/uavgso-sitl-dir" 2>/dev/null || autopilot_dir)"
    "$dir/stop.sh" "$1"
    ;;
  *) usage ;;
esac
