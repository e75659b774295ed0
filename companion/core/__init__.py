"""The functional core: pure, synchronous, clock-free step functions on immutable records."""
