"""Perception frontend and its result type."""
