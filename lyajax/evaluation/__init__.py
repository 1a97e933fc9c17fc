"""Evaluation of trained runs: ``lyajax eval RUN_DIR`` and its building blocks.

- :mod:`lyajax.evaluation.protocols` -- the perturbation protocols (impulse, constant
  impulse, sinusoid, parameter sweeps) as arrays, so that one compiled program evaluates
  every protocol value at once;
- :mod:`lyajax.evaluation.episodes` -- one evaluation episode with per-episode records
  (return, costs, length, termination, peak |observation|, recovery times), vmapped over
  conditions x seeds x episodes by :func:`lyajax.evaluation.episodes.evaluate_grid`;
- :mod:`lyajax.evaluation.loading` -- a run directory's trained policies (final
  ``params.npz`` or the latest ``checkpoint.npz``) and the env to evaluate them on;
- :mod:`lyajax.evaluation.summary` -- per-seed and pooled statistics with confidence
  intervals, the JSON / CSV files and the printed table;
- :mod:`lyajax.evaluation.command` -- the ``lyajax eval`` sub-command.
"""
