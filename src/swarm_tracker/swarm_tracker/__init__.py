"""swarm_tracker."""
