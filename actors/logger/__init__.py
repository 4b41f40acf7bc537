"""The logger actor: one log file per component, in the report's line format."""
