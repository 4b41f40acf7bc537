"""The Foxglove actor: streams a run live to the Foxglove app over a loopback websocket."""
