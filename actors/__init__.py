"""The MetalPhoenix actors: body, controller, agent and logger, each a separate process."""
