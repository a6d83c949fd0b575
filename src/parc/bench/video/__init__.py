"""The paper's experiments on simulated video (``parc bench video-exp1`` / ``parc bench video-exp2``).

- :func:`run_exp1` (:mod:`.exp1`) — experiment 1, Figs. 5 and 6: activity and plan confusion matrices on
  simulated Teadomain video, with a static and a moving camera;
- :func:`run_exp2` (:mod:`.exp2`) — experiment 2, Fig. 7: PARC on simulated video against recognition
  alone on the true observations, by scenario completion.

Each sequence is independent; ``workers`` runs them on the shared executor (:mod:`parc.scoring.executor`),
one task per sequence. Everything is seeded.
"""

from __future__ import annotations

from parc.bench.video.exp1 import run_exp1
from parc.bench.video.exp2 import run_exp2
from parc.bench.video.sequences import SeqResult, confusion, match_episodes

__all__ = ["SeqResult", "confusion", "match_episodes", "run_exp1", "run_exp2"]
