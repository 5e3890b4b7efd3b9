#!/usr/bin/env bash
# PX4 SITL (SIH quadrotor): sitl/px4.sh start|stop WORKDIR. See sitl/sitl.sh.
exec "$(dirname "${BASH_SOURCE[0]}")/sitl.sh" px4 "$@"
