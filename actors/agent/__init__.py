"""The agent actor: the mission — configuration (with hot reload), start, goal, failure, results."""
