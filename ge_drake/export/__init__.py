"""Export: what the simulated arm did, or what `plan` planned for it, as files a real UR5e runs.

Owns the arm's limits and the validation every motion passes (`limits`), resampling and
TOPP-RA retiming (`retiming`), a primitive planned kinematically from the arm's joints
(`planned`), the CSV / URScript / ROS 2 writers (`writers`), the read-back
checks (`checks`), the replay through the station (`replay`) and the command
(`python -m ge_drake.export`, `__main__`). Conventions and formats: `writers`' docstring.

May import: `core`, `planning`, `sim`.
"""
