"""Ablation switches of the paper's evaluation applied to the perception input.

"Familiarity off" holds every familiarity score at one fixed value: a constant
shifts every tile alike, so neither the mixer nor the look-around can prefer
unexplored places any more, exactly the paper's truncation to a fixed value.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hal.perception import Perception


def fix_familiarity(p: Perception, value: float | None) -> Perception:
    """``p`` with familiarity replaced by ``value`` everywhere; unchanged when ``value`` is None."""
    if value is None:
        return p
    return replace(p, familiarity=np.full(p.familiarity.shape, float(value)))
