"""Benchmarks of the scenes and of the local runner (`make bench`, `make bench-runner`)."""
