"""Tests of the job system: real Celery workers on a real Redis, against the real store."""
