"""The seed paper's experiments in simulation, and a pluggable executor for seeded sweeps.

* :mod:`selfsense.experiments.executor`: :func:`run_trials` on serial, process-pool or Dask
  executors, with per-trial seeds so results do not depend on the executor;
* :mod:`selfsense.experiments.paper`: Figs. 2b, 2d, 3 and 5 of the seed paper, each a
  function returning numbers and arrays, and :func:`write_figures`.

``python docs/scripts/reproduce_paper.py`` runs them all and writes ``docs/reproduction.md``.
"""
from selfsense.experiments.executor import Trial, default_workers, run_trials, trial_seed, trials
from selfsense.experiments.paper import (PAPER, SensedRun, SensingConfig, fig2b, fig2d, fig3, fig5, sense,
                                         sense_trial, write_figures)

__all__ = [
    "PAPER",
    "SensedRun",
    "SensingConfig",
    "Trial",
    "default_workers",
    "fig2b",
    "fig2d",
    "fig3",
    "fig5",
    "run_trials",
    "sense",
    "sense_trial",
    "trial_seed",
    "trials",
    "write_figures",
]
