"""GE-Grasp target-oriented grasping in dense clutter, as a Drake-based, model-checked planner.

The pipeline's packages, each importing only from those below it (pyproject.toml's import
contract): `study` | `export` (and `learning` above them) over `sim` over `planning` over
`perception` over `core`. The commands (`python -m ge_drake.run_episode`, `benchmark`,
`collect`, `train`, `crosscheck`, `export`) are thin modules on top.
"""
