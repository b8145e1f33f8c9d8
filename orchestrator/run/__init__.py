"""Run plumbing on top of the core: the Python session API, the CLI runner and its run
folders, the recording sinks (Rerun, MCAP), replay and ``info``."""
