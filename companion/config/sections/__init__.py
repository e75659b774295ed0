"""One module per config section; each subsystem owns its section's parameters."""
