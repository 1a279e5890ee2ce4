"""Tests of the deployment files: docker-compose.yml, the Dockerfiles, the env example."""
