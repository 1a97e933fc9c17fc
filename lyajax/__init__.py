"""lyajax: Lyapunov-based RL with stability and safety guarantees, in pure JAX."""

# envs_jax first: it sets the XLA:CPU flag that must precede JAX's first computation
# (envs_jax.xla_cpu), so every entry point through lyajax gets it.
import envs_jax  # noqa: F401

__version__ = "0.1.0"
