#!/usr/bin/env bash
# Upload (and verify) a mission to PX4 SITL, which sends its GCS link to UDP 14550: uavgso listens there.
# Usage: sitl/px4_upload.sh MISSION|FILE.plan [extra uavgso upload options]
# PX4_GCS_PORT=14540 selects the offboard/API link instead (e.g. when QGroundControl holds 14550).
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: $0 MISSION|FILE.plan [uavgso upload options]" >&2
  exit 2
fi
mission=$1; shift
port=${PX4_GCS_PORT:-14550}
uavgso upload "$mission" --connection "udpin:127.0.0.1:${port}" --autopilot px4 --timeout-s 20 "$@"
uavgso download --connection "udpin:127.0.0.1:${port}" --autopilot px4 -o "${OUT:-px4-onboard.plan}"
