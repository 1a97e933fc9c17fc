"""Trainers: the off-policy and the on-policy loop (the only two loops)."""
