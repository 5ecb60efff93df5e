"""Checkpoints trained here from our scripted experts, and the loaders that turn them into policies."""
