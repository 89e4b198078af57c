"""An accepted observation as the messages the bridge publishes: the minicity pose and its
Foxglove twins (so a recording shows every body in Foxglove's 3D panel, in frame `world`)."""

from __future__ import annotations

from mocap_bridge.observation import Observation
from schemas.foxglove import FrameTransform, Pose, PoseInFrame, Quaternion, Time, Vector3
from schemas.header import Header
from schemas.vehicle import MocapPose


def mocap_pose(obs: Observation, header: Header) -> MocapPose:
    return MocapPose(
        header=header,
        body=obs.body,
        frame=obs.frame,
        capture_ns=obs.capture_ns,
        x=obs.x,
        y=obs.y,
        z=obs.z,
        qx=obs.qx,
        qy=obs.qy,
        qz=obs.qz,
        qw=obs.qw,
        tracked=True,  # an occluded body is left out of its frame, never sent untracked
        origin=obs.origin,
        latency_ns=obs.latency_ns,
    )


def pose_in_frame(obs: Observation, frame_id: str) -> PoseInFrame:
    """The pose at its capture time (Foxglove places it by `timestamp`)."""
    return PoseInFrame(
        timestamp=Time.from_ns(obs.capture_ns),
        frame_id=frame_id,
        pose=Pose(Vector3(obs.x, obs.y, obs.z), Quaternion(obs.qx, obs.qy, obs.qz, obs.qw)),
    )


def frame_transform(obs: Observation, parent: str) -> FrameTransform:
    """`parent` → body transform: the body's own frame is named after it."""
    return FrameTransform(
        timestamp=Time.from_ns(obs.capture_ns),
        parent_frame_id=parent,
        child_frame_id=obs.body,
        translation=Vector3(obs.x, obs.y, obs.z),
        rotation=Quaternion(obs.qx, obs.qy, obs.qz, obs.qw),
    )

