"""MuJoCo tasks on MJX (thesis §5-1-3, 5-1-4, 5-1-6). Registered lazily: mujoco is
imported only when one of these envs is made."""
