"""Reachable sets around plans, collision checks and control-set synthesis."""
