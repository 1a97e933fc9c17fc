"""lyajax: Lyapunov-based RL with stability and safety guarantees, in pure JAX."""

__version__ = "0.1.0"
