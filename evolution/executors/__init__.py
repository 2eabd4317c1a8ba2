"""Where evaluation runs: local processes (local.py) or a Ray cluster (ray_cluster.py)."""
