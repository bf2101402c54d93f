"""Planning: from an observation to a decision.

Owns the primitives' key poses (`primitives`), the SCT generators and action masks
(`generators`), the exact FCL model check (`model_check`) and its column scenes (`columns`), the
camera-only scene model (`scene_model`), the one candidate check the policy
and the data collector share (`candidates`), the evaluators (`evaluators/`), the blocker rule
(`blockers`), the comparison policies (`baselines`) and GE-Grasp's policy (`policy`).

May import: `core`, `perception`. The one exception, named in the import contract: the model
check's scene still comes from the simulator's truth (`sim.truth`, through
`candidates.model_checker`) until the planner models the scene from its camera (issue 28).
"""
