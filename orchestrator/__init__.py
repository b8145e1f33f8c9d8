"""The co-simulation master, the run plumbing and the studies (see README.md)."""

__version__ = "0.1.0"
