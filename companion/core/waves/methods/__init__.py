"""One module per deck-motion method, each behind :class:`companion.core.waves.protocol.DeckEstimator`
with its own frozen state record and (when it has parameters) its own table ``[waves.<name>]``.
The registry (:mod:`companion.core.waves.registry`) lists them."""
