"""The landing mission's finite-state machine."""
