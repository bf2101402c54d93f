"""Shared ground: what every stage reads and no stage owns.

Owns the configuration (`config`), input validation and one-line errors (`validation`), atomic
files and the repository's folders (`files`), the RG2's geometry (`gripper`, the one source of
truth the Drake model, the FCL model, the SCT and the masks derive from), the block shapes
(`blocks`), user meshes and their convex pieces (`meshes`), scene descriptions and the files
they come from (`scene`, `scene_files`, `cases/`), the decision records a policy returns
(`decisions`), resumable job logs and worker pools (`jobs`), what stops a long run cleanly
(signals, write faults, one run per folder: `signals`; a local Ray cluster that dies with its
driver: `reaper`), and stage timing (`timing`).

May import: nothing else of ge_drake.
"""
