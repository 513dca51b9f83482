"""Serve a running mission or a replayed bag to Foxglove, live."""
