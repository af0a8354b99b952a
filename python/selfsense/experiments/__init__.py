"""The seed paper's experiments in simulation, and a pluggable executor for seeded sweeps.

* :mod:`selfsense.experiments.executor`: :func:`run_trials` on serial, process-pool or Dask
  executors, with per-trial seeds so results do not depend on the executor;
* :mod:`selfsense.experiments.paper`: Figs. 2b, 2d, 3 and 5 of the seed paper, each a
  function returning numbers and arrays, and :func:`write_figures`;
* :mod:`selfsense.experiments.realtime`: Fig. 4, real-time validation with the calibration
  running inside the core pipeline on the streamed codes (:func:`fig4`);
* :mod:`selfsense.experiments.emco`: Fig. 6, the EMCO C80 set-up through the circuit
  simulator, with the distortion above 3.3 kV (:func:`fig6`).

``python docs/scripts/reproduce_paper.py`` runs them all and writes ``docs/reproduction.md``.
"""

from selfsense.experiments.emco import PAPER_FIG6, emco_run, fig6
from selfsense.experiments.executor import Trial, default_workers, run_trials, trial_seed, trials
from selfsense.experiments.paper import (
    PAPER,
    SensedRun,
    SensingConfig,
    fig2b,
    fig2d,
    fig3,
    fig5,
    sense,
    sense_trial,
    trek_board,
    write_figures,
)
from selfsense.experiments.realtime import PAPER_FIG4, fig4

__all__ = [
    "PAPER",
    "PAPER_FIG4",
    "PAPER_FIG6",
    "SensedRun",
    "SensingConfig",
    "Trial",
    "default_workers",
    "emco_run",
    "fig2b",
    "fig2d",
    "fig3",
    "fig4",
    "fig5",
    "fig6",
    "run_trials",
    "sense",
    "sense_trial",
    "trial_seed",
    "trek_board",
    "trials",
    "write_figures",
]
