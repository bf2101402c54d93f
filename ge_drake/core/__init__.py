"""Shared ground."""
