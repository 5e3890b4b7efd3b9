#!/usr/bin/env bash
# ArduCopter SITL: sitl/ardupilot.sh start [-w] WORKDIR | stop WORKDIR. See sitl/sitl.sh.
exec "$(dirname "${BASH_SOURCE[0]}")/sitl.sh" ardupilot "$@"
