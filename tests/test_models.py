"""The model files: fresh from their definitions, and the UR5e's kinematics equal to UR's DH."""

import numpy as np
import pytest

from ge_drake.sim.model_files import UR5E_URDF, all_model_files
from ge_drake.sim.station import ARM_JOINTS, make_control_plant

# UR's published UR5e DH table (standard DH), independent of the URDF.
DH_D = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
DH_A = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
DH_ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def dh_forward_kinematics(q: np.ndarray) -> np.ndarray:
    """4 x 4 pose of the flange in the base frame from the DH table alone."""
    T = np.eye(4)
    for theta, d, a, alpha in zip(q, DH_D, DH_A, DH_ALPHA):
        ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
        T = T @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return T


def test_generated_model_files_are_fresh():
    stale = [str(path) for path, text in all_model_files().items() if not path.exists() or path.read_text() != text]
    assert not stale, f"run `python -m ge_drake.sim.model_files`; stale: {stale}"


def test_forward_kinematics_matches_dh_over_1000_configurations():
    plant, _ = make_control_plant()
    context = plant.CreateDefaultContext()
    flange = plant.GetFrameByName("flange")
    rng = np.random.default_rng(7)
    worst_mm = 0.0
    worst_rot = 0.0
    for _ in range(1000):
        q = rng.uniform(-np.pi, np.pi, 6)
        plant.SetPositions(context, q)
        X = flange.CalcPoseInWorld(context).GetAsMatrix4()
        T = dh_forward_kinematics(q)
        worst_mm = max(worst_mm, 1000 * np.linalg.norm(X[:3, 3] - T[:3, 3]))
        worst_rot = max(worst_rot, np.abs(X[:3, :3] - T[:3, :3]).max())
    assert worst_mm < 0.1
    assert worst_rot < 1e-6


def test_joint_limits_are_the_ur5e_limits():
    plant, _ = make_control_plant()
    assert [
        plant.get_joint(i).name() for i in plant.GetJointIndices() if plant.get_joint(i).num_positions() == 1
    ] == list(ARM_JOINTS)
    np.testing.assert_allclose(plant.GetVelocityUpperLimits(), np.full(6, np.pi))
    upper = plant.GetPositionUpperLimits()
    np.testing.assert_allclose(upper, [2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])
    np.testing.assert_allclose(plant.GetPositionLowerLimits(), -upper)
    assert "0.1625" in UR5E_URDF.read_text()


def test_gripper_geometry_drives_the_drake_model():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    from ge_drake.core.gripper import RG2
    from ge_drake.sim.model_files import RG2_SDF

    plant = MultibodyPlant(0.0)
    model = Parser(plant).AddModels(str(RG2_SDF))[0]
    plant.Finalize()
    joint = plant.GetJointByName("finger_right_joint", model)
    assert joint.position_upper_limits()[0] == pytest.approx(RG2.max_opening_m / 2)
    tool = plant.GetFrameByName("tool", model)
    np.testing.assert_allclose(tool.GetFixedPoseInBodyFrame().translation(), RG2.p_GT)


def test_the_pool_is_parsed_as_one_world_whatever_its_files_folder_is_called(tmp_path, monkeypatch):
    """The pool's models in one SDFormat world (one parse, not one per body): mesh URIs made
    absolute, a folder with a space and an ampersand included (Drake reads file:// paths as they
    are; the XML needs its escapes)."""
    import shutil

    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    import ge_drake.sim.model_files as model_files
    from ge_drake.core.files import MODELS_DIR

    folder = tmp_path / "R&D x"
    shutil.copytree(MODELS_DIR / "blocks", folder)
    monkeypatch.setattr(model_files, "block_sdf_path", lambda name: folder / f"{name}.sdf")
    world = model_files.pool_world_sdf(["cube", "arch", "cube"])
    assert f"<uri>file://{tmp_path}/R&amp;D x/pieces/arch_0.obj</uri>" in world
    plant = MultibodyPlant(0.001)
    models = Parser(plant).AddModelsFromString(world, "sdf")
    assert [plant.GetModelInstanceName(m) for m in models] == ["cube_pool0", "arch_pool1", "cube_pool2"]
    assert plant.HasBodyNamed("arch", models[1])
