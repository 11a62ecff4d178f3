"""Reliability tooling: a mutation fuzzer over every file the project reads (see ``RELIABILITY.md``)."""
