"""Rollout actors: a pure rollout loop (rollout.py) wrapped by a process shell (worker.py) and a Ray actor."""
