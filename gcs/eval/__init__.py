"""Evaluation: traces, metrics, completion semantics, protocols, the Phase-I runner, tables.

- :mod:`gcs.eval.trace` — ``Trace`` / ``SegmentInfo``: the data every metric reads.
- :mod:`gcs.eval.protocol` — ``Protocol``, ``load_protocol``: every threshold and window.
- :mod:`gcs.eval.metrics` — ``segment_metrics``, ``evaluate_trace`` → ``TrialResult``; pooling.
- :mod:`gcs.eval.completion` — ``strict`` (eq. 8), ``grace`` (eq. 9), ``failure_label``.
- :mod:`gcs.eval.benchmark` — ``TrialSpec``, ``run_spec``, ``run_benchmark`` (``gcs bench``).
- :mod:`gcs.eval.tables` — ``Table`` and the Phase-I / Stage-A / Stage-B / Phase-II builders.

Nothing is imported here so that ``gcs.sim`` can use the trace without pulling in the rest.
"""
