"""Inner loops: the forward RL problem behind the apprenticeship outer loop."""

from apprenticeship.inner_loops.base import InnerLoop, InnerLoopResponse
from apprenticeship.inner_loops.replay import ReplayInnerLoop
from apprenticeship.inner_loops.tabular import TabularInnerLoop

__all__ = ["InnerLoop", "InnerLoopResponse", "ReplayInnerLoop", "TabularInnerLoop"]
