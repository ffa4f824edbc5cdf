"""The tf tree from joint states: the composed chain base_link -> foot equals the thesis' FK."""

from __future__ import annotations

import math

import numpy as np
import pinocchio
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nbt_common import LEGS
from nbt_model.kinematics import forward_base
from nbt_model.urdf_gen import URDF_PATH
from nbt_tools.tf_tree import TfTree, TfTreeError

TREE = TfTree(URDF_PATH.read_text())
angle = st.floats(-1.2, 1.2)


def _se3(tf: dict) -> pinocchio.SE3:
    t, r = tf["transform"]["translation"], tf["transform"]["rotation"]
    return pinocchio.SE3(pinocchio.Quaternion(r["w"], r["x"], r["y"], r["z"]).matrix(),
                         np.array([t["x"], t["y"], t["z"]]))


def _chain_to_base(transforms: list[dict], frame: str) -> tuple[pinocchio.SE3, list[str]]:
    by_child = {tf["child_frame_id"]: tf for tf in transforms}
    pose, path = pinocchio.SE3.Identity(), [frame]
    while frame in by_child:
        pose = _se3(by_child[frame]) * pose
        frame = by_child[frame]["header"]["frame_id"]
        path.append(frame)
    return pose, path


@given(leg=st.sampled_from(LEGS), q=st.tuples(angle, angle, angle))
def test_composed_tf_chain_equals_thesis_forward_kinematics(leg: str, q: tuple[float, float, float]) -> None:
    names = (f"{leg}_shoulder_pitch_joint", f"{leg}_shoulder_roll_joint", f"{leg}_knee_joint")
    transforms = TREE.static_transforms() + TREE.joint_transforms(dict(zip(names, q)), 0)
    pose, path = _chain_to_base(transforms, f"{leg}_foot")
    assert path[-1] == "base_link"
    np.testing.assert_allclose(pose.translation, forward_base(leg, q), atol=1e-12)


def test_one_transform_per_joint_with_stamp() -> None:
    moving = TREE.joint_transforms({}, 1_250_000_000)
    assert len(moving) == len(TREE.movable_joints) == 16
    assert moving[0]["header"]["stamp"] == {"sec": 1, "nanosec": 250_000_000}
    static = TREE.static_transforms()
    assert len(static) == 8  # {leg}_shoulder_fixed_joint and {leg}_foot_fixed_joint
    children = [tf["child_frame_id"] for tf in moving + static]
    assert len(children) == len(set(children))


def test_knee_rotation_is_about_its_axis() -> None:
    tf = next(t for t in TREE.joint_transforms({"rr_knee_joint": 0.8}, 0) if t["child_frame_id"] == "rr_lower_leg")
    r = tf["transform"]["rotation"]
    assert (r["x"], r["y"], r["z"], r["w"]) == pytest.approx((0.0, math.sin(0.4), 0.0, math.cos(0.4)), abs=1e-12)


def test_unknown_joints_are_ignored_and_non_finite_rejected() -> None:
    assert len(TREE.joint_transforms({"tail_joint": 1.0}, 0)) == 16
    with pytest.raises(TfTreeError, match="lf_knee_joint"):
        TREE.joint_transforms({"lf_knee_joint": math.nan}, 0)


@pytest.mark.parametrize("urdf", ["<robot", "<robot name='x'/>"])
def test_bad_urdf_raises(urdf: str) -> None:
    with pytest.raises(TfTreeError):
        TfTree(urdf)


def test_continuous_and_prismatic_joints() -> None:
    urdf = """<robot name="wheel"><link name="base"/><link name="wheel"/><link name="slider"/>
      <joint name="spin" type="continuous"><parent link="base"/><child link="wheel"/><axis xyz="0 0 1"/></joint>
      <joint name="slide" type="prismatic"><parent link="base"/><child link="slider"/><axis xyz="1 0 0"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    by_child = {t["child_frame_id"]: t["transform"] for t in TfTree(urdf).joint_transforms(
        {"spin": 3.0, "slide": 0.25}, 0)}
    assert by_child["wheel"]["rotation"]["z"] == pytest.approx(math.sin(1.5))
    assert by_child["slider"]["translation"]["x"] == pytest.approx(0.25)
