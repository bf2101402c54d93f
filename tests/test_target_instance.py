"""The target's cells as the camera-only planner takes them: an instance the segmentation ran
from the target into a grey neighbour gives the target its own color's cells and their blended
rims, and the neighbour's part back to the neighbour (perception.target_instance); a hole in
the frame at the depth edge between them is the taller one's (perception.visibility)."""

import numpy as np

from ge_drake.core.blocks import LABEL_COLORS
from ge_drake.perception.segmentation import opening
from ge_drake.perception.target_instance import TARGET_SHARE, target_instances, target_rgb
from ge_drake.perception.visibility import hole_owners

GREEN, GREY = np.array(LABEL_COLORS["green"]), np.array(LABEL_COLORS["block"])


def run_into_a_neighbour() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(instances, target mask, color heightmap): a green block (rows 20-39, columns 20-49) with a
    blended rim on its right, and a grey block beside it (columns 51-79) whose shaded side
    (columns 51-55) the segmentation put in the green block's instance 0; the rest of the grey
    block is instance 1."""
    instances = np.full((60, 100), -1)
    color = np.zeros((60, 100, 3), np.uint8)
    color[20:40, 20:50] = GREEN
    color[20:40, 50] = (GREEN + GREY) // 2  # the edge pixel between the two
    color[20:40, 51:56] = GREY * 0.4  # the grey block's side, turned from the light
    color[20:40, 56:80] = GREY
    instances[20:40, 20:56] = 0
    instances[20:40, 56:80] = 1
    mask = opening(np.all(color == GREEN, axis=-1))
    mask[20:40, 46:50] = False  # the mask's opening and the noise leave the target's edge out
    return instances, mask, color


def test_the_target_keeps_its_color_and_its_rim_and_gives_the_neighbour_its_side():
    instances, mask, color = run_into_a_neighbour()
    assert (instances[mask] == 0).all() and mask.sum() >= TARGET_SHARE * (instances == 0).sum()  # mostly the target's
    out, target = target_instances(instances, mask, color)
    assert (out[20:40, 20:51] == target).all()  # the green block, its edge beyond the mask, and the rim
    assert (out[20:40, 52:80] == 1).all()  # the grey side rejoins the grey block
    assert (out[20:40, 51] != target).all()
    assert (out == target).sum() < (instances == 0).sum()


def test_without_the_color_image_an_instance_mostly_inside_the_mask_is_the_targets_whole():
    instances, mask, _ = run_into_a_neighbour()
    out, target = target_instances(instances, mask)
    assert (out[instances == 0] == target).all() and (out[instances == 1] == 1).all()


def test_a_piece_of_another_color_with_no_neighbour_keeps_its_instance():
    instances, mask, color = run_into_a_neighbour()
    instances[instances == 1] = -1  # the grey block beyond its side unseen
    out, target = target_instances(instances, mask, color)
    assert (out[20:40, 52:56] == 0).all() and 0 != target


def test_the_targets_color_is_its_lit_tops():
    color = np.zeros((10, 10, 3), np.uint8)
    color[:, :6] = GREEN
    color[:, 6:] = GREEN * 0.5  # a side face, dimmer
    assert np.allclose(target_rgb(color, np.ones((10, 10), bool)), GREEN)


def test_a_hole_at_a_depth_edge_is_the_highest_object_under_its_ceiling_and_a_shadow_keeps_its_caster():
    """Holes where a 4 cm block meets the 2.5 cm target, which the shadow rule gave to the target
    (its first cell toward the nadir): one the rays leave 4.5 cm over is the block's, one they
    leave 3 cm over the target's. A 3 x 3 unseen region (a shadow) and a hole beside it are left
    as they are."""
    owners = np.full((40, 40), -1)
    owners[10:30, 5:20], owners[10:30, 20:35] = 0, 1  # the block, the target
    heights = np.where(owners == 0, 0.04, np.where(owners == 1, 0.025, 0.0))
    seen = np.ones((40, 40), bool)
    seen[15, 19:21], heights[15, 19:21] = False, 0.045  # holes at the edge, and their ceilings
    seen[18, 19:21], heights[18, 19:21] = False, 0.03
    seen[22:25, 22:25] = False  # a shadow, too large for a hole
    seen[22, 21] = False  # a cell beside the shadow: one region with it
    owners[~seen] = 1  # the shadow rule's verdict
    occupied = seen & (heights > 0.005)
    out = hole_owners(owners, seen, occupied, heights)
    assert (out[15, 19:21] == 0).all() and (out[18, 19:21] == 1).all()
    assert (out[22:25, 22:25] == 1).all() and out[22, 21] == 1
    assert (out[seen] == owners[seen]).all()
