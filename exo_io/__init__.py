"""Bags (array read/write, crash-safe mcap), the config and its schema, importers."""
