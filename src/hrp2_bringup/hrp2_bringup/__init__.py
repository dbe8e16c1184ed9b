"""Graph orchestration library, configuration and the MCAP recorder node."""
