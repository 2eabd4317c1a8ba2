"""The command line (`sagabot ...`): thin, it only parses and calls."""
