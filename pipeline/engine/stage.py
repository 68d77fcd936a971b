"""What one stage's execution shares between the sequential path (:class:`~motorlab.pipeline.engine.
engine.Engine`) and the concurrent one (:mod:`motorlab.pipeline.engine.scheduler`): its random
seed and the error that names it when it fails."""
from __future__ import annotations

import hashlib

import numpy as np


class StageFailed(RuntimeError):
    def __init__(self, stage: str, err: BaseException):
        super().__init__(f"stage {stage} failed: {type(err).__name__}: {err}")
        self.stage, self.err = stage, err


def stage_seed(root_seed: int, base: str) -> np.random.SeedSequence:
    h = int(hashlib.sha256(base.encode()).hexdigest()[:16], 16)
    return np.random.SeedSequence([int(root_seed), h])
