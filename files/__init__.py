"""Plain persisted data: atomic writes (atomic.py) and the one mechanism that reads, checks and
writes the TOML configuration files (config.py)."""
