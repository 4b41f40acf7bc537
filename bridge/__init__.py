"""The bridge: Zenoh transport, key expressions, message schemas and the actor runtime."""
