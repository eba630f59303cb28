import os
import xml.etree.ElementTree as ET

import numpy as np

import r2rdreamer.sim  # noqa: F401  (selects the offscreen GL backend before mujoco loads)
import mujoco

from r2rdreamer.robot.descriptions import PANDA_ARM_JOINTS, PANDA_EE_LINK, link_names, panda_urdf


def test_panda_urdf_is_one_description_for_mujoco_and_the_pipeline():
    urdf = panda_urdf()
    assert urdf.is_file() and panda_urdf() == urdf  # cached
    root = ET.parse(urdf).getroot()
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and not any(m.endswith(".dae") for m in meshes), "MuJoCo cannot read DAE"
    for m in meshes:
        path = m if os.path.isabs(m) else urdf.parent / m
        assert os.path.isfile(path), m
    colours = {c.get("rgba") for c in root.iter("color")}
    assert len(colours) >= 3, "visual materials keep the arm's white / dark-grey colours"
    assert PANDA_EE_LINK in link_names(urdf)
    model = mujoco.MjModel.from_xml_path(str(urdf))
    for name in PANDA_ARM_JOINTS:
        assert model.joint(name).type == mujoco.mjtJoint.mjJNT_HINGE
    data = mujoco.MjData(model)
    data.qpos[:7] = [0.0, -0.6, 0.0, -2.4, 0.0, 1.8, 0.785]
    mujoco.mj_kinematics(model, data)
    tcp = data.xpos[model.body(PANDA_EE_LINK).id]
    assert 0.3 < tcp[0] < 0.5 and abs(tcp[1]) < 1e-6 and 0.3 < tcp[2] < 0.55
    assert np.isfinite(model.mesh_vert).all()


def test_a_recorded_urdf_path_from_another_machine_falls_back_to_the_built_in_description(tmp_path):
    import pytest

    from r2rdreamer.core.errors import InputError
    from r2rdreamer.robot.descriptions import resolve_urdf

    assert resolve_urdf("panda", "/elsewhere/.cache/panda.urdf") == panda_urdf()
    assert resolve_urdf("panda", str(panda_urdf())) == panda_urdf()
    mine = tmp_path / "mine.urdf"
    mine.write_text("<robot name='x'/>")
    assert resolve_urdf("panda", "/elsewhere/panda.urdf", mine) == mine
    with pytest.raises(InputError, match="robot 'ur5' has no URDF on this machine; pass its URDF with --urdf"):
        resolve_urdf("ur5", "/elsewhere/ur5.urdf")
    with pytest.raises(InputError, match="URDF not found"):
        resolve_urdf("panda", None, tmp_path / "missing.urdf")
