"""Geometry (pure): quaternions, SE(3), Unity axes, the transform buffer,
the human head frame and headset alignment.

Conventions (docs/architecture.md, "Frames and conventions"), said once and
used everywhere:

* right-handed, x forward, y left, z up, metres, seconds;
* quaternions are ``(x, y, z, w)`` arrays (``quat_xyzw``);
* ``T_a_b`` is a ``(4, 4)`` float64 matrix: the pose of frame ``b`` in frame
  ``a``, mapping points from ``b`` to ``a``; chains cancel inner indices,
  ``T_map_cam = T_map_base @ T_base_cam``;
* plural function names are batch forms over ``(n, 4, 4)`` / ``(n, 4)`` /
  ``(n, 3)``; singular ones broadcast where they can.

Quick reference::

    from sarw_edge import geometry as g
    T_map_base = g.matrix_from_pose([1, 2, 0], g.quat_from_yaw(0.5))
    p, q = g.pose_from_matrix(T_map_base)              # (3,), (4,) xyzw
    T_base_map = g.invert_transform(T_map_base)
    pts_map = g.transform_points(T_map_base, pts_base)  # (n, 3) -> (n, 3)
    Ts = g.matrices_from_poses(positions, quats)        # (n, 4, 4)
    T = g.matrix_from_pose_msg(frame.pose)              # protocol Pose -> (4, 4)
    pose = g.pose_msg_from_matrix(T)                    # (4, 4) -> protocol Pose
    g.compose_pose_msgs(a, b); g.invert_pose_msg(a)     # the same on Poses, in floats (per message)
    g.quat_slerp(q0, q1, 0.3); g.yaw_from_quat(q); g.quat_multiply(a, b)

    buf = g.TransformBuffer(tolerance=0.1)
    buf.set_static("base_link", "camera", T_base_cam)
    buf.add_frame(transforms_frame)                     # protocol Transforms
    T_map_cam = buf.lookup("map", "camera", t)          # raises TransformError

    g.position_ros_from_unity(p_u); g.quat_ros_from_unity(q_u)
    g.mesh_ros_from_unity(vertices_u, faces_u)          # winding swapped

Cameras: a robot's ``camera`` frame is the optical frame (z forward, x right,
y down); ``T_base_cam = g.camera_mount(position, pitch=...)``;
``g.PinholeCamera.from_info(camera_info).project(pts_cam)`` (OpenCV distortion).

Humans (paper III-A)::

    up = g.up_in_camera(T_map_cam)
    est = g.head_from_detection(detection, up)     # 3D keypoints -> T_cam_head, yaw sigma
    est = g.head_from_pixels(detection, depth_m, camera, up)   # 2D keypoints + depth
    aligner = g.Aligner()
    aligner.add_headset(human_id, stamp, T_holo_head)          # headset odometry
    aligner.observe([g.HeadSighting(stamp, robot_id, p_map, yaw_map, sigma)])  # -> human ids
    aligner.alignment(human_id).T_map_holo; aligner.head_in_map(human_id, stamp)

Errors: :class:`~sarw_edge.errors.GeometryError` for degenerate input,
:class:`~sarw_edge.errors.TransformError` for lookups that cannot be answered.
"""

from __future__ import annotations

from sarw_edge.geometry.aligner import Aligner, AlignerParams, AlignmentEstimate, HeadSighting
from sarw_edge.geometry.buffer import TransformBuffer
from sarw_edge.geometry.camera import R_BODY_OPTICAL, PinholeCamera, camera_mount
from sarw_edge.geometry.head import (
    HEAD_KEYPOINTS,
    HeadEstimate,
    HeadLimits,
    depth_at,
    depth_image_m,
    head_from_detection,
    head_from_pixels,
    head_from_points,
    head_keypoints,
    up_in_camera,
)
from sarw_edge.geometry.quaternions import (
    IDENTITY_QUAT_XYZW,
    check_quat,
    matrix_from_quat,
    quat_angle,
    quat_canonical,
    quat_conjugate,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_from_rpy,
    quat_from_yaw,
    quat_inverse,
    quat_mean,
    quat_multiply,
    quat_rotate,
    quat_slerp,
    rpy_from_quat,
    yaw_from_quat,
)
from sarw_edge.geometry.transforms import (
    check_points,
    check_transform,
    compose_pose_msgs,
    concat,
    interpolate_transform,
    invert_pose_msg,
    invert_transform,
    invert_transforms,
    level_transform,
    matrices_from_poses,
    matrix_from_pose,
    matrix_from_pose_msg,
    matrix_from_rotation_translation,
    matrix_from_transform_msg,
    matrix_from_yaw,
    pose_from_matrix,
    pose_msg_from_matrix,
    poses_from_matrices,
    rotate_vectors,
    transform_error,
    transform_msg_from_matrix,
    transform_points,
    transform_points_f32,
    yaw_of_transform,
)
from sarw_edge.geometry.unity import (
    UNITY_TO_ROS,
    mesh_ros_from_unity,
    mesh_unity_from_ros,
    pose_ros_from_unity,
    pose_unity_from_ros,
    position_ros_from_unity,
    position_unity_from_ros,
    quat_ros_from_unity,
    quat_unity_from_ros,
    scale_ros_from_unity,
    scale_unity_from_ros,
)
from sarw_edge.geometry.yaw_fit import HeadsetTrack, YawFit, fit_yaw_translation, wrap_angle

__all__ = [
    "HEAD_KEYPOINTS",
    "IDENTITY_QUAT_XYZW",
    "R_BODY_OPTICAL",
    "UNITY_TO_ROS",
    "Aligner",
    "AlignerParams",
    "AlignmentEstimate",
    "HeadEstimate",
    "HeadLimits",
    "HeadSighting",
    "HeadsetTrack",
    "PinholeCamera",
    "TransformBuffer",
    "YawFit",
    "camera_mount",
    "check_points",
    "check_quat",
    "check_transform",
    "compose_pose_msgs",
    "concat",
    "depth_at",
    "depth_image_m",
    "fit_yaw_translation",
    "head_from_detection",
    "head_from_pixels",
    "head_from_points",
    "head_keypoints",
    "interpolate_transform",
    "invert_pose_msg",
    "invert_transform",
    "invert_transforms",
    "level_transform",
    "matrices_from_poses",
    "matrix_from_pose",
    "matrix_from_pose_msg",
    "matrix_from_quat",
    "matrix_from_rotation_translation",
    "matrix_from_transform_msg",
    "matrix_from_yaw",
    "mesh_ros_from_unity",
    "mesh_unity_from_ros",
    "pose_from_matrix",
    "pose_msg_from_matrix",
    "pose_ros_from_unity",
    "pose_unity_from_ros",
    "poses_from_matrices",
    "position_ros_from_unity",
    "position_unity_from_ros",
    "quat_angle",
    "quat_canonical",
    "quat_conjugate",
    "quat_from_axis_angle",
    "quat_from_matrix",
    "quat_from_rpy",
    "quat_from_yaw",
    "quat_inverse",
    "quat_mean",
    "quat_multiply",
    "quat_ros_from_unity",
    "quat_rotate",
    "quat_slerp",
    "quat_unity_from_ros",
    "rotate_vectors",
    "rpy_from_quat",
    "scale_ros_from_unity",
    "scale_unity_from_ros",
    "transform_error",
    "transform_msg_from_matrix",
    "transform_points",
    "transform_points_f32",
    "up_in_camera",
    "wrap_angle",
    "yaw_from_quat",
    "yaw_of_transform",
]
