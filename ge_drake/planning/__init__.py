"""Planning: from an observation to a decision.

Owns the primitives' key poses (`primitives`), the SCT generators and action masks
(`generators`), the exact model check (`model_check`), its scenes as FCL geometry (`fcl_scene`),
as column boxes (`columns`) and as a raster of columns (`column_raster`), the camera-only scene
model (`scene_model`), the one candidate check the policy and the data collector share
(`candidates`), the evaluators (`evaluators/`), the blocker rule (`blockers`), the comparison
policies (`baselines`), GE-Grasp's policy (`policy`) and its decision log (`decision_log`).

May import: `core`, `perception`. The one exception, named in the import contract: the model
check's scene still comes from the simulator's truth (`sim.truth`, through
`candidates.model_checker`) until the planner models the scene from its camera (issue 28).
"""
