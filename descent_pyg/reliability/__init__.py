"""Reliability tooling: a mutation fuzzer over every file the project reads (see ``docs/reliability.md``)."""
