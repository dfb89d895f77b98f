"""Dialogue (in progress)."""
