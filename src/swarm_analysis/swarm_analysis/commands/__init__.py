"""Sub-commands of swarm-analysis, one module each (see swarm_analysis.cli)."""
