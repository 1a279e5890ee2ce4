"""Tests of the gateway: the public API through real processes (gateway, store, Redis, workers)."""
