"""The OnRobot RG2 gripper, defined once.

Frame G is the gripper's mounting frame, coincident with the UR5e flange frame F (UR's tool0):
z_G points out of the flange along the approach direction, x_G is the jaw axis (the fingers
move along +-x_G), y_G = z_G x x_G. The tool frame T (the grasp point) sits on the z_G axis,
between the finger pads.

The Drake model (models/rg2/rg2.sdf), the FCL model, the SCT sample offsets and the action masks
all derive from `RG2`; nothing else states these numbers.

Sizes: the RG2 datasheet gives a 0-110 mm stroke, up to 40 N grip force and a 213 x 149 x 36 mm
envelope; the finger pads are modelled as boxes of the pad's size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BoxPart:
    """An axis-aligned box in frame G: center p_GBo (m) and full size (m)."""

    name: str
    p_GBo: tuple[float, float, float]
    size: tuple[float, float, float]


@dataclass(frozen=True)
class RG2Geometry:
    max_opening_m: float = 0.110
    max_grip_force_n: float = 40.0
    body_size_m: tuple[float, float, float] = (0.062, 0.036, 0.110)  # x, y, z
    coupling_radius_m: float = 0.0375
    coupling_length_m: float = 0.012
    finger_thickness_m: float = 0.013  # along the jaw axis x_G
    finger_width_m: float = 0.024  # across the jaw axis, along y_G
    finger_length_m: float = 0.085  # along z_G, below the body
    finger_mass_kg: float = 0.05
    body_mass_kg: float = 0.65
    tool_above_fingertip_m: float = 0.010  # grasp point T sits this far above the fingertips
    finger_speed_m_s: float = 0.275  # rate of change of the opening: the 110 mm stroke in 0.4 s
    # Pre-grasp openings an adaptive grasp may use, widest first (GEConfig.adaptive_opening):
    # in dense clutter a fully open hand finds no room beside a block, a narrower one often does.
    # The narrowest leaves 10 mm a side around the blocks' widest grasped extent (50 mm).
    min_pregrasp_opening_m: float = 0.070
    pregrasp_opening_step_m: float = 0.020

    # --- derived lengths (metres, frame G) ---
    @property
    def body_bottom_z_m(self) -> float:
        return self.coupling_length_m + self.body_size_m[2]

    @property
    def fingertip_z_m(self) -> float:
        return self.body_bottom_z_m + self.finger_length_m

    @property
    def p_GT(self) -> np.ndarray:
        """Grasp point T in G."""
        return np.array([0.0, 0.0, self.fingertip_z_m - self.tool_above_fingertip_m])

    @property
    def pregrasp_openings_m(self) -> tuple[float, ...]:
        """The adaptive grasp's openings, widest (the full stroke) first."""
        n = int(np.floor((self.max_opening_m - self.min_pregrasp_opening_m) / self.pregrasp_opening_step_m + 1e-9))
        return tuple(round(self.max_opening_m - k * self.pregrasp_opening_step_m, 6) for k in range(n + 1))

    def opening_or_max(self, opening_m: float | None) -> float:
        """A grasp's pre-grasp opening: the one given, or the full stroke; refused outside it."""
        if opening_m is None:
            return self.max_opening_m
        if not 0.0 < opening_m <= self.max_opening_m + 1e-9:
            raise ValueError(f"grasp opening {opening_m!r} m: expected a value in (0, {self.max_opening_m}]")
        return float(opening_m)

    @property
    def max_finger_travel_m(self) -> float:
        """Travel of each finger from closed (pads touching) to fully open."""
        return self.max_opening_m / 2

    def finger_center_x_m(self, opening_m: float) -> float:
        """x_G of the right finger's center for a given opening between the pads."""
        return opening_m / 2 + self.finger_thickness_m / 2

    def finger_box(self, side: int, opening_m: float) -> BoxPart:
        """One finger (side +1 or -1) as a box in G, at the given pad opening."""
        z_c = self.body_bottom_z_m + self.finger_length_m / 2
        return BoxPart(
            name=f"finger_{'right' if side > 0 else 'left'}",
            p_GBo=(side * self.finger_center_x_m(opening_m), 0.0, z_c),
            size=(self.finger_thickness_m, self.finger_width_m, self.finger_length_m),
        )

    def body_box(self) -> BoxPart:
        z_c = self.coupling_length_m + self.body_size_m[2] / 2
        return BoxPart(name="body", p_GBo=(0.0, 0.0, z_c), size=self.body_size_m)

    def parts(self, opening_m: float) -> list[BoxPart]:
        """The gripper as boxes (coupling approximated by its bounding box) at an opening."""
        coupling = BoxPart(
            name="coupling",
            p_GBo=(0.0, 0.0, self.coupling_length_m / 2),
            size=(2 * self.coupling_radius_m, 2 * self.coupling_radius_m, self.coupling_length_m),
        )
        return [coupling, self.body_box(), self.finger_box(+1, opening_m), self.finger_box(-1, opening_m)]

    # --- derived heightmap quantities (cells) ---
    def finger_zone_offsets_px(self, resolution_m: float, opening_m: float | None = None) -> tuple[int, int]:
        """Distances from the grasp center, along the jaw axis, of the two sample rows of each
        finger zone: the open finger's inner face and outer face (at the full stroke unless
        `opening_m` is given)."""
        inner = self.opening_or_max(opening_m) / 2
        outer = inner + self.finger_thickness_m
        return int(round(inner / resolution_m)), int(round(outer / resolution_m))

    def across_offsets_px(self, resolution_m: float) -> tuple[int, int, int]:
        """Sample offsets across the jaw axis: the finger's center line and its two edges."""
        half = int(round(self.finger_width_m / 2 / resolution_m))
        return -half, 0, half

    def grasp_mask_size_px(self, resolution_m: float) -> tuple[int, int]:
        """(length along the jaw axis, width across it) of the open gripper's footprint."""
        length = 2 * (self.max_opening_m / 2 + self.finger_thickness_m)
        return int(round(length / resolution_m)), int(round(self.finger_width_m / resolution_m))

    def closed_footprint_m(self) -> tuple[float, float]:
        """(along jaw axis, across) extent of the closed fingers, which do the pushing."""
        return 2 * self.finger_thickness_m, self.finger_width_m

    def push_mask_size_px(self, push_length_m: float, resolution_m: float) -> tuple[int, int]:
        """(length along the push, width across it) swept by the closed fingers, which push side
        by side: the jaw axis lies across the push (primitives.plan_push)."""
        jaw_extent, finger_width = self.closed_footprint_m()
        length = push_length_m + finger_width
        return int(round(length / resolution_m)), int(round(jaw_extent / resolution_m))


RG2 = RG2Geometry()
