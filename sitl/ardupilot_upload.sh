#!/usr/bin/env bash
# Upload (and verify) a mission to ArduPilot SITL, which serves TCP 5760: uavgso connects to it.
# Right after boot ArduPilot refuses uploads with MAV_MISSION_NO_SPACE ("Only 0 items are supported") for
# about 2 s; uavgso upload waits that out by itself (up to 15 s).
# Usage: sitl/ardupilot_upload.sh MISSION|FILE.plan [extra uavgso upload options]
# AP_CONNECTION overrides the link, e.g. AP_CONNECTION=tcp:127.0.0.1:5762 (SERIAL1) or
# AP_CONNECTION=udpin:127.0.0.1:14551 behind MAVProxy.
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: $0 MISSION|FILE.plan [uavgso upload options]" >&2
  exit 2
fi
mission=$1; shift
exec uavgso upload "$mission" --connection "${AP_CONNECTION:-tcp:127.0.0.1:5760}" --autopilot ardupilot \
  --timeout-s 20 "$@"
