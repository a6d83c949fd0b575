"""Scoring PARC on labelled traces and learning a library's probabilities from them (docs/evaluation.md).

- :mod:`parc.evaluation.traces` — labelled traces (plain ``goal : a1 a2 …``, the sampler's JSON lines, CSV), read
  whole (``load_traces``) or streamed (``iter_traces``);
- :mod:`parc.evaluation.baselines` — data-driven baselines (per-goal Markov chain, unigram naive Bayes);
- :mod:`parc.evaluation.scoring` — the metrics of ``parc eval`` and the runner;
- :mod:`parc.evaluation.report` — CSV, Markdown, JSON and a plot;
- :mod:`parc.evaluation.forward_backward` — the exact forward-backward on the execution model (the E-step);
- :mod:`parc.evaluation.fit` — maximum-likelihood fitting by EM (``parc library fit``).
"""

from parc.evaluation.traces import LabelledTrace, iter_traces, load_traces

__all__ = ["LabelledTrace", "iter_traces", "load_traces"]
