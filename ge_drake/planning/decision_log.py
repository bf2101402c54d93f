"""What one GE-Grasp decision did, stage by stage, for episode.json: the candidates each stage
proposed, removed, probed and scored, the values, the rule that chose, and the stages' times.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from ge_drake.planning.candidates import CheckedCandidates
from ge_drake.planning.generators import Candidates


@dataclass
class StageCounts:
    proposed: int = 0  # sampled by the generator (SCT-valid by construction, or the fallback push)
    removed_by_exact: int = 0
    probed: int = 0  # grasps: the target's own probes that passed the model check and were added
    scored: int = 0


@dataclass
class DecisionLog:
    """What one decision did, for episode.json."""

    grasp: StageCounts = field(default_factory=StageCounts)
    push: StageCounts = field(default_factory=StageCounts)
    sct_valid_grasps: int = 0  # over the whole region of interest, before sampling
    sct_valid_pushes: int = 0
    fallback_push: bool = False
    best_grasp_value: float | None = None
    best_push_value: float | None = None
    rule: str = ""
    chosen: dict[str, Any] | None = None
    wall_s: dict[str, float] = field(default_factory=dict)  # generate, check, evaluate

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def log_proposals(log: DecisionLog, checked: CheckedCandidates, grasps: Candidates) -> None:
    """The generate and check stages' counts and times, into the decision's log."""
    generated = checked.generated
    log.sct_valid_grasps, log.sct_valid_pushes = generated.n_grasp_valid, generated.n_push_valid
    log.fallback_push = generated.used_fallback_push
    log.grasp.proposed, log.push.proposed = checked.proposed_grasps, checked.proposed_pushes
    log.grasp.removed_by_exact = log.grasp.proposed - len(grasps) + log.grasp.probed
    log.push.removed_by_exact = log.push.proposed - len(checked.pushes)
    log.wall_s.update(checked.wall_s)
