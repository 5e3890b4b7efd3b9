"""Tests against real PX4 and ArduPilot SITL (marker ``sitl``); a package, so that its conftest is not ``conftest``."""
