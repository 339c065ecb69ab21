"""swarm-inspect's stand-in for ros2cli (which is not installable from PyPI)."""
