"""swarm_sim."""
