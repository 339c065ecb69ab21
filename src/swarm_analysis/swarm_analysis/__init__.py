"""swarm_analysis."""
