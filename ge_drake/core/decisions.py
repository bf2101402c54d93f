"""What a policy hands to execution: a decision (one primitive at one pixel and angle), or no
action with its reason. Plain records, below every stage that makes or reads them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class Decision:
    primitive: Literal["grasp", "push", "edge_push"]
    pixel: tuple[int, int]
    angle_rad: float
    score: float | None = None
    source: str = "baseline"
    opening_m: float | None = None  # a grasp's pre-grasp opening; None: the RG2's full stroke
    raise_m: float = 0.0  # a grasp's height above the rule's (T 4 cm below the surface)


@dataclass(frozen=True)
class NoAction:
    """A policy's answer when it sees the target but has nothing it may execute (in model-checked
    mode: every candidate failed the exact check); the episode stops with the reason."""

    reason: str
