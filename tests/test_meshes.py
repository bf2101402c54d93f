"""Any mesh as an object: five everyday, non-convex meshes nobody here modelled
(tests/data/meshes, from pybullet_data) are decomposed once and cached, settle on the table,
show in the heightmap at their true height, and are grasped by the baseline in isolation.

Their pieces come from tests/data/mesh_cache (conftest.py copies it into the session's cache):
one test decomposes a mesh for real, in an empty cache. What a first and a cached load cost
is measured by benchmarks/bench_mesh_cache.py, not asserted here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ge_drake.core.blocks import LABEL_COLORS, SHAPES
from ge_drake.core.config import Config
from ge_drake.core.meshes import load_mesh_pieces, mesh_shape_name, read_obj
from ge_drake.core.scene import ObjectSpec, SceneSpec, random_scene, resting_z_m
from ge_drake.core.scene_files import load_case, load_preset, mesh_folder
from ge_drake.planning.baselines import baseline_policy
from ge_drake.sim.episode import prepare_scene, run_episode
from ge_drake.sim.execution import execute
from ge_drake.sim.observe import observe
from ge_drake.sim.station import StationCache, build_station, capacity_for
from ge_drake.study.benchmark import Protocol, pool_capacity, trial_pool

MESH_DIR = Path(__file__).parent / "data" / "meshes"
SCALES = {"mug": 0.6, "bunny": 0.04, "duck": 0.04, "teddy": 0.07, "shape_sorter": 0.15}
# Each mesh's start orientation (roll, pitch, yaw, degrees): upright as its file has it.
UPRIGHT_DEG = {
    "mug": (0, 0, 0),
    "bunny": (90, 0, 0),
    "duck": (90, 0, 0),
    "teddy": (90, 0, 0),
    "shape_sorter": (0, 0, 0),
}


def mesh_station() -> StationCache:
    """One station whose pool holds the five meshes (built once, not once per new mesh)."""
    stations = StationCache(Config())
    stations.station = build_station(Config(), capacity=capacity_for([single(name) for name in SCALES]))
    return stations


@pytest.fixture(scope="module")
def cache():
    return mesh_station()


def single(name: str, yaw_deg: float = 0.0, xy=(-0.5, 0.0)) -> SceneSpec:
    shape = mesh_shape_name(MESH_DIR / f"{name}.obj", SCALES[name])
    roll, pitch, yaw = np.deg2rad(UPRIGHT_DEG[name]) + np.deg2rad([0, 0, yaw_deg])
    from pydrake.math import RollPitchYaw

    z = resting_z_m(shape, RollPitchYaw(roll, pitch, yaw).ToRotationMatrix()) + 0.002
    obj = ObjectSpec(shape, "red", LABEL_COLORS["red"], (xy[0], xy[1], z), (float(roll), float(pitch), float(yaw)))
    return SceneSpec("case", f"{name}-alone-yaw{yaw_deg:g}", (obj,), 0)


def test_the_decomposition_is_made_once_and_then_read_from_the_cache(tmp_path, monkeypatch):
    """A real CoACD run in an empty cache; the second load reads the entry the first wrote and
    runs no decomposition."""
    import ge_drake.core.meshes as meshes

    monkeypatch.setenv("GE_DRAKE_CACHE", str(tmp_path))
    runs, decompose = [], meshes._coacd_pieces
    monkeypatch.setattr(meshes, "_coacd_pieces", lambda *a: runs.append(1) or decompose(*a))
    first = load_mesh_pieces(MESH_DIR / "shape_sorter.obj", SCALES["shape_sorter"])
    assert len(runs) == 1
    assert first.method == "coacd" and 2 <= len(first.pieces) <= 12
    assert first.cache_dir.parent == tmp_path / "meshes" and (first.cache_dir / "pieces.npz").is_file()
    written = (first.cache_dir / "pieces.npz").stat().st_mtime_ns
    second = load_mesh_pieces(MESH_DIR / "shape_sorter.obj", SCALES["shape_sorter"])
    assert len(runs) == 1, "the second load decomposed again"
    assert second.cache_dir == first.cache_dir and (second.cache_dir / "pieces.npz").stat().st_mtime_ns == written
    assert all(np.array_equal(a, b) for a, b in zip(first.pieces, second.pieces))


def test_the_shipped_pieces_are_the_ones_the_recipe_names():
    """tests/data/mesh_cache holds an entry for each test mesh under the cache key of today's
    recipe (a changed recipe needs `python tests/data/make_mesh_cache.py`)."""
    from conftest import MESH_CACHE

    for name, scale in SCALES.items():
        made = load_mesh_pieces(MESH_DIR / f"{name}.obj", scale)
        assert (MESH_CACHE / made.cache_dir.name / "pieces.npz").is_file(), made.cache_dir.name


@pytest.mark.parametrize("name", sorted(SCALES))
def test_each_mesh_is_non_convex_and_its_pieces_fill_its_box(name):
    made = load_mesh_pieces(MESH_DIR / f"{name}.obj", SCALES[name])
    assert made.method == "coacd", "these five are not convex: the hull alone would fill their hollows"
    pieces = np.vstack(made.pieces)
    extent = np.asarray(made.extent_m)
    assert np.all(pieces.max(axis=0) - pieces.min(axis=0) >= 0.9 * extent)  # the pieces span the mesh
    assert np.all(np.abs(pieces).max(axis=0) <= extent / 2 + 1e-3)  # and stay inside its box
    assert 0.03 <= extent.max() <= 0.1


def test_a_cube_mesh_is_its_own_hull(tmp_path):
    """A convex OBJ needs no decomposition: one piece, its hull."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    path = tmp_path / "box.obj"
    path.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join("f " + " ".join(map(str, f)) + "\n" for f in faces)
    )
    made = load_mesh_pieces(path, 0.04)
    assert made.method == "convex_hull" and len(made.pieces) == 1
    assert np.allclose(made.extent_m, 0.04)
    assert read_obj(path)[1].shape == (12, 3)


@pytest.mark.parametrize("name", sorted(SCALES))
def test_each_mesh_settles_and_shows_at_its_true_height(cache, name):
    spec = single(name)
    station = cache.for_scene(spec)
    settle, _ = prepare_scene(station, spec)
    assert settle["settled"], settle
    X_WO = station.object_poses()[0]
    p_WV = X_WO.multiply(SHAPES[spec.objects[0].shape].vertices_O().T)
    true_top = float(p_WV[2].max())
    assert abs(float(p_WV[2].min())) < 0.004, "resting on the table"
    obs = observe(station, spec)
    seen_top = float(obs.depth_heightmap_m[obs.target_mask].max())
    assert abs(seen_top - true_top) <= 0.002, (seen_top, true_top)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SCALES))
def test_the_baseline_lifts_each_mesh_alone_in_one_grasp(cache, name):
    """One grasp per mesh, upright and unturned; the rate over five turns is measured by
    benchmarks/bench_mesh_grasps.py (a study, not a check: it cost the suite 43 s)."""
    record = run_episode(cache, single(name), max_motions=1, out_dir=None, policy=baseline_policy, executor=execute)
    assert record.result["success"], f"{name}: {record.result}"


def test_presets_and_case_files_name_meshes_with_a_scale(tmp_path):
    preset = tmp_path / "mugs.txt"
    preset.write_text(f"red {MESH_DIR / 'mug.obj'}@0.6 -0.5 0.0 0.03 0 0 0\nblock 4.obj -0.6 0.05 0.026 0 0 0\n")
    spec = load_preset(preset)
    assert spec.target.shape == mesh_shape_name(MESH_DIR / "mug.obj", 0.6) and spec.objects[1].shape == "cube"
    case = MESH_DIR / "case.yaml"
    try:
        case.write_text("objects:\n  - {mesh: duck.obj, scale: 0.04, color: red, xy: [-0.5, 0.0], target: true}\n")
        assert load_case(case).target.shape == mesh_shape_name(MESH_DIR / "duck.obj", 0.04)
    finally:
        case.unlink()
    bad = tmp_path / "bad.txt"
    bad.write_text("red fork.obj -0.5 0.0 0.03 0 0 0\n")
    with pytest.raises(ValueError, match="unknown mesh 'fork.obj'"):
        load_preset(bad)


def test_random_clutter_draws_half_its_objects_from_a_mesh_folder_and_can_aim_at_one():
    meshes = mesh_folder(MESH_DIR)
    assert len(meshes) == 5
    for seed in range(5):
        spec = random_scene(10, seed, meshes=meshes, target_is_mesh=True)
        kinds = [o.shape.startswith("mesh:") for o in spec.objects]
        assert sum(kinds) == 5 and kinds[spec.target_index] and spec.target.label != "block"
    assert random_scene(10, 3).objects == random_scene(10, 3, meshes=()).objects  # blocks alone: unchanged


def test_the_exact_checker_sees_a_mesh_through_its_pieces(cache):
    from ge_drake.planning.model_check import ExactChecker
    from ge_drake.sim.truth import scene_from_station

    spec = single("mug")
    station = cache.for_scene(spec)
    prepare_scene(station, spec)
    obs = observe(station, spec)
    checker = ExactChecker(scene_from_station(station), obs.depth_heightmap_m, workspace=station.config.workspace)
    rows, cols = np.nonzero(obs.target_mask)
    center = (int(np.median(rows)), int(np.median(cols)))
    closes = [checker.grasp(center, a)[1] for a in np.linspace(0, np.pi, 8, endpoint=False)]
    assert any(closes)  # the pads' closing region meets the mug's pieces
    far = (center[0], min(center[1] + 80, 223))
    assert not checker.grasp(far, 0.0)[1]


HARD_DIR = Path(__file__).parent / "data" / "hard_meshes"


def test_a_mesh_whose_pieces_faulted_drake_settles_now(cache):
    """pybullet's random_urdfs/004 at its scale: its CoACD pieces held vertices micrometres apart
    and Drake's hydroelastic contact raised "Cannot instantiate plane from normal" in the first
    settle (bench_mesh_corpus, before issue 30's fix). Welded pieces settle."""
    import yaml

    from ge_drake.core.meshes import WELD_M

    ((name, scale),) = yaml.safe_load((HARD_DIR / "meshes.yaml").read_text()).items()
    made = load_mesh_pieces(HARD_DIR / name, scale)
    for piece in made.pieces:  # on the grid, no two vertices closer than a grid step
        assert np.allclose(piece / WELD_M, np.round(piece / WELD_M), atol=1e-6)
        gaps = np.linalg.norm(piece[:, None] - piece[None], axis=-1) + np.eye(len(piece))
        assert gaps.min() >= WELD_M - 1e-9
    spec = SceneSpec(
        "case",
        "hard",
        (
            ObjectSpec(
                mesh_shape_name(HARD_DIR / name, scale), "red", LABEL_COLORS["red"], (-0.5, 0.0, 0.12), (0.3, 0.2, 0.1)
            ),
        ),
        0,
    )
    settle, _ = prepare_scene(cache.for_scene(spec), spec)
    assert settle["settled"], settle


def test_a_piece_is_welded_and_a_sheet_has_none():
    from ge_drake.core.meshes import MIN_PIECE_THICKNESS_M, usable_piece

    rng = np.random.default_rng(0)
    box = np.array([[x, y, z] for x in (0, 0.02) for y in (0, 0.03) for z in (0, 0.01)], float)
    crowded = np.vstack([box, box + rng.normal(0, 2e-6, box.shape)])  # every corner twice, micrometres apart
    welded = usable_piece(crowded)
    assert welded is not None and len(welded) == 8
    sheet = box * [1, 1, MIN_PIECE_THICKNESS_M / 0.02]  # half the least thickness
    assert usable_piece(sheet) is None


def _box_obj(path: Path, size: tuple[float, float, float]) -> None:
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * size
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    path.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join("f " + " ".join(map(str, f)) + "\n" for f in faces)
    )


def test_a_mesh_folder_sized_to_fit_and_a_pool_per_trial_of_its_meshes(tmp_path):
    """`--mesh-size-mm`: each mesh's largest extent, whatever its file's units (meshes.yaml
    ignored). A novel protocol pools blocks over all trials but meshes per trial: a corpus
    of hundreds would not fit in one pool (issue 30); a trial's station holds its own meshes."""
    _box_obj(tmp_path / "inches.obj", (1.0, 2.0, 0.5))
    _box_obj(tmp_path / "millimetres.obj", (10.0, 30.0, 20.0))
    (tmp_path / "meshes.yaml").write_text("inches.obj: 0.0254\nmillimetres.obj: 0.001\n")
    sized = mesh_folder(tmp_path, size_mm=60)
    assert [max(SHAPES[s].extent_m) for s in sized] == pytest.approx([0.06, 0.06], abs=1e-6)
    assert [max(SHAPES[s].extent_m) for s in mesh_folder(tmp_path)] == pytest.approx([2 * 0.0254, 0.03])

    config = Config()
    protocol = Protocol("novel", ("objects10",), trials=4, meshes=sized)
    blocks = pool_capacity(protocol, config)
    assert blocks and not any(s.startswith("mesh:") for s in blocks)
    pools = [trial_pool(blocks, protocol.scene(job, config)) for job in protocol.jobs()]
    assert all(sum(n for s, n in pool.items() if s.startswith("mesh:")) == 5 for pool in pools)
    different = next(p for p in pools[1:] if p != pools[0])
    stations = StationCache(config)
    first = stations.with_pool(pools[0])
    assert stations.with_pool(dict(pools[0])) is first  # the same pool: the station is kept
    second = stations.with_pool(different)
    meshes_held = {s: len(e) for s, e in second.blocks.by_shape.items() if s.startswith("mesh:")}
    assert second is not first and meshes_held == {s: n for s, n in different.items() if s.startswith("mesh:")}
