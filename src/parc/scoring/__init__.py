"""The scoring floor shared by the experiments (:mod:`parc.bench`) and ``parc eval`` (:mod:`parc.evaluation`):
how tasks run (:mod:`~parc.scoring.executor`: in-process, worker processes or Dask), how progress is shown
(:mod:`~parc.scoring.progress`), the metrics both report (:mod:`~parc.scoring.metrics`) and how results are
written (:mod:`~parc.scoring.report`: CSV, Markdown, JSON, plots). Neither harness imports the other.
"""
