"""Deck-motion mode identification, Kalman observer and prediction."""
