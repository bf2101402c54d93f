"""Perception: from the camera's frames to what the planner reads.

Owns the back-projected heightmaps (`heightmaps`), object masks on their grid (`masks`), the
color segmenter a real camera's target mask comes from (`segmentation`) and the `Observation`
type (`observation`).

May import: `core`. Never the simulator: the station's camera is rendered in `sim.observe`.
"""
