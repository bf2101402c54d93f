"""Perception: from the camera's frames to what the planner reads.

Owns the camera frame and its camera (`frame`), the back-projected heightmaps (`heightmaps`),
object masks on their grid (`masks`), the color segmenter a real camera's target mask comes from
(`segmentation`), instances segmented from the heightmaps (`instances`), the target's cells
among them (`target_instance`), what unseen cells can hold (`visibility`), frames on disk
(`frame_files`) and a user's frame files checked (`frame_inputs`), the observation of a frame
(`perceive`) and the `Observation` type (`observation`).

May import: `core`. Never the simulator: the station's camera is rendered in `sim.observe`.
"""
