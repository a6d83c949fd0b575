"""The defaults every part shares, written once (the paper's values unless docs/paper-notes.md says otherwise).

>>> PARTICLES, FUSION_WEIGHT
(1000, 0.2)
"""

from __future__ import annotations

__all__ = ["FUSION_WEIGHT", "PARTICLES", "RECOGNIZER"]

#: particles of the particle filter (``pf`` without ``:N``, ``--particles``, the demo, the bench's ``pf``)
PARTICLES = 1000
#: Eq. 2's weight λ of goal recognition's predictions in activity fusion (``fusion: true``)
FUSION_WEIGHT = 0.2
#: the recognizer spec used when none is given: exact when the state space is small, else the particle filter
RECOGNIZER = "auto"
