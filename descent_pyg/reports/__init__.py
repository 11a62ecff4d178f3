"""End-to-end jobs that produce report folders (the quickstart)."""
