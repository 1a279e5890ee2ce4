"""Tests of the session store (`interpretrt.store`)."""
