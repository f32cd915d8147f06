"""Rerun recording helpers: the meshes sit where MuJoCo puts the visual geoms."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from latentcgan.recording import rerun_recordings as rrec


def test_mesh_frames_compose_to_mujoco_geom_poses(scene):
    q = np.array([0.3, -1.0, 1.2, -0.5, 0.8, 0.2])
    poses = scene.body_poses(q)  # also leaves the scene's data at q
    meshes = rrec.robot_meshes(scene)
    assert len(meshes) == 20
    for path, mesh in meshes:
        body, g = path.split("/")[2], int(path.rsplit("_", 1)[1])
        p, wxyz = poses[body]
        rb = Rotation.from_quat([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])
        world = p + rb.apply(mesh["pos"])
        rot = rb * Rotation.from_quat(mesh["xyzw"])
        assert np.allclose(world, scene.data.geom_xpos[g], atol=1e-9), path
        assert np.allclose(rot.as_matrix(), scene.data.geom_xmat[g].reshape(3, 3), atol=1e-9)
        assert mesh["faces"].max() < len(mesh["vertices"])
        assert np.allclose(np.linalg.norm(mesh["normals"], axis=1), 1.0, atol=1e-3)
