"""Native (C) FMUs: the shared FMI 2.0 plumbing, the ports header and the build."""
