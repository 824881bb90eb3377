"""Experiments: end-to-end runs and reproductions built on the library."""
