"""ur10_bringup: scenario files and launch-free graph scripts (no Python API)."""
