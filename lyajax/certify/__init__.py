"""Sampled Lyapunov certificates of trained policies (``lyajax certify``; docs/certificates.md).

- :mod:`lyajax.certify.spec` -- per algorithm: the Lyapunov candidate, the cost signal and
  the theorem (MSS, thesis Theorem 1; UUB, Theorem 3);
- :mod:`lyajax.certify.samples` -- vmapped rollouts and per-transition residuals;
- :mod:`lyajax.certify.stats` -- violation rate, alpha3 margins, alpha1/alpha2, bound A-7;
- :mod:`lyajax.certify.search` -- the expected residual at any state, gradient ascent;
- :mod:`lyajax.certify.certificate` -- :func:`certify_policy`, :func:`certify_run`;
- :mod:`lyajax.certify.command` -- the sub-command (:func:`register`) and its files.
"""

from lyajax.certify.command import register

__all__ = ["register"]
