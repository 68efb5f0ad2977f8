"""The paper's evaluation reproduced (issue 10): pure study functions and the driver.

Modules:

* :mod:`.flight_metrics` -- per-flight figures of Table I: thrust energy as a per-sample sum and a
  time integral, its split into the hover part and the rest, RMS errors with and without the
  take-off transient, saturated samples.
* :mod:`.rank_statistics` -- Spearman rank correlation, medians with spread, paired differences of
  neighbouring structures over noise seeds.
* :mod:`.bootstrap`, :mod:`.permutation_test`, :mod:`.uncertainty` -- bootstrap intervals
  over the structures, permutation p-values, the "not resolved" rule and failed structures
  ranked worst (issue 18).
* :mod:`.flight_outcome` -- failed flights: never lifted, touched down, diverged.
* :mod:`.fault_tolerance` -- single-module losses: the LP hover margin of every loss.
* :mod:`.raw_data` -- flights.csv / structures.csv with JSON Schemas, study_inputs.json.
* :mod:`.scheduling` -- local processes or Dask distributed for the flights and Fig. 7.
* :mod:`.study` -- the studies (Fig. 3, Fig. 5, Table I / Fig. 6 regimes, Fig. 7) as functions of
  seeds and sizes, returning frozen dataclasses.
* :mod:`.handoff` -- what one run hands the report and the figures: ``StudyResults`` (with the
  run's ``Plan`` and ``RunEnvironment``).
* :mod:`.figures`, :mod:`.report` -- the PNG figures (layouts drawn by
  ``modquad_opt.plot.draw_layout``) and ``docs/results.md``.
* :mod:`.reproduce` -- ``python -m modquad_bringup.evaluation.reproduce [--quick]``, what
  ``ros2_ws/reproduce.sh`` runs.

None of them imports rclpy.
"""
