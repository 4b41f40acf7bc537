"""Fleet tests: several robots, each its own launch, on one Zenoh network."""
