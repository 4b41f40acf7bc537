"""Integration tests: the controller and a body together, in process, checked against the maze."""
