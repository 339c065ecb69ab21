"""Test support of swarm_tracker: a webcam-like renderer independent of core.render."""
