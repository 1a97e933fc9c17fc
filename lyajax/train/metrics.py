"""The metric names and reductions, re-exported from their home :mod:`lyajax.metrics`."""

from lyajax.metrics import *  # noqa: F403
from lyajax.metrics import masked_mean, mean  # noqa: F401
