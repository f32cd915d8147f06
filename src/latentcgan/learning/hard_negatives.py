"""Extension (issue 11): real-checker hard negatives for the colliding sheet between regions.

A loss sampled at uniform z barely sees the thin colliding sheet that separates the region
postures' codes (~1 % of the cube), yet every region-to-region line crosses it. Every
``hardneg_every`` steps the training loop *mines* it: for each condition of the batch, latent
lines between encoded start/goal-region postures (the dataset's ``endpoints`` pool: flange in a
region box, >= 5 cm from the shelf and floor) are generated, ``G(line)`` is checked with the real
MuJoCo checker (:meth:`Scene.check`), and the colliding codes with their postures go to a
per-condition replay buffer. Each step then draws ``hardneg_fraction`` x batch size entries of
the batch's conditions from the buffer:

- D sees the stored postures as colliding data (L_col on exactly these postures, with the
  paper's switch weight, lambda_col or lambda_col_shelf, times ``lambda_hardneg_d``);
- G gets an extra GAN term on the stored *codes*: ``-log D(G(z_hard, c))`` times
  ``lambda_hardneg_g``, so G is pushed to move these codes' postures out of what D now knows
  collides — only the colliding line points, unlike the classifier line penalty
  (``lambda_line``), which hit every line point and collapsed G;
- with ``lambda_hardneg_push`` > 0, G also gets the real checker's own direction (issue 24): at
  mining, each colliding posture's contacts closer than ``hardneg_push_m`` give the deficit
  s = sum(push_m - d_i) and its gradient in the scaled joints (MuJoCo's contact normals through
  ``mj_jac``, :func:`contact_push`); the term is the hinge of its linearisation,
  max(0, s + grad s . (G(z_hard, c) - x_mined)), so G moves exactly these codes' postures the way
  that frees them, as far as the linearisation says is enough, without going through D.

Randomness comes from the buffer's own generator (seeded from ``train.seed``), so a run with
the extension off draws exactly the batches it drew before. The buffer is part of the resume
checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import torch

from latentcgan.world.scene import (
    JOINT_LOWER,
    JOINT_NAMES,
    JOINT_UPPER,
    Condition,
    Scene,
    unscale_joints,
)

#: Offset of the buffer's generator seed from ``train.seed`` (any fixed value).
SEED_OFFSET = 7919


@dataclass
class HardNegatives:
    """Per-condition ring buffers of colliding line codes ``z`` (C, cap, 6), their scaled
    postures ``x`` (C, cap, 6) and shelf-collision flags ``shelf`` (C, cap); ``count`` and
    ``head`` (C,). ``mined``/``found`` count the checked and colliding line postures.
    ``deficit`` (C, cap) and ``grad`` (C, cap, 6) hold :func:`contact_push`'s deficit and its
    gradient in the scaled joints at mining (zeros unless the push term is on)."""

    z: torch.Tensor
    x: torch.Tensor
    shelf: torch.Tensor
    count: torch.Tensor
    head: torch.Tensor
    rng: torch.Generator
    deficit: torch.Tensor
    grad: torch.Tensor
    mined: int = 0
    found: int = 0

    @classmethod
    def empty(cls, n_conditions: int, capacity: int, seed: int) -> HardNegatives:
        return cls(
            z=torch.zeros(n_conditions, capacity, 6),
            x=torch.zeros(n_conditions, capacity, 6),
            shelf=torch.zeros(n_conditions, capacity, dtype=torch.bool),
            count=torch.zeros(n_conditions, dtype=torch.long),
            head=torch.zeros(n_conditions, dtype=torch.long),
            rng=torch.Generator().manual_seed(seed + SEED_OFFSET),
            deficit=torch.zeros(n_conditions, capacity),
            grad=torch.zeros(n_conditions, capacity, 6),
        )

    def add(
        self,
        column: int,
        z: torch.Tensor,
        x: torch.Tensor,
        shelf: torch.Tensor,
        deficit: torch.Tensor | None = None,
        grad: torch.Tensor | None = None,
    ) -> None:
        """Append rows to condition ``column``'s ring (the oldest are overwritten)."""
        cap = self.z.shape[1]
        for i in range(len(z)):
            h = int(self.head[column])
            self.z[column, h], self.x[column, h], self.shelf[column, h] = z[i], x[i], shelf[i]
            self.deficit[column, h] = 0.0 if deficit is None else deficit[i]
            self.grad[column, h] = 0.0 if grad is None else grad[i]
            self.head[column] = (h + 1) % cap
        self.count[column] = min(cap, int(self.count[column]) + len(z))

    def draw(self, columns: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """One entry per requested condition column (B,): z (B, 6), x (B, 6), shelf (B,),
        ``valid`` (B,) float, 0 where that condition's buffer is still empty, deficit (B,) and
        grad (B, 6)."""
        counts = self.count[columns]
        pick = (torch.rand(len(columns), generator=self.rng) * counts.clamp(min=1)).long()
        valid = (counts > 0).float()
        return (
            self.z[columns, pick],
            self.x[columns, pick],
            self.shelf[columns, pick],
            valid,
            self.deficit[columns, pick],
            self.grad[columns, pick],
        )

    def state_dict(self) -> dict:
        return {
            "z": self.z,
            "x": self.x,
            "shelf": self.shelf,
            "count": self.count,
            "head": self.head,
            "rng": self.rng.get_state(),
            "mined": self.mined,
            "found": self.found,
            "deficit": self.deficit,
            "grad": self.grad,
        }

    def load_state_dict(self, state: dict) -> None:
        for key in ("z", "x", "shelf", "count", "head"):
            getattr(self, key).copy_(state[key])
        for key in ("deficit", "grad"):  # absent from checkpoints of before the push term
            if key in state:
                getattr(self, key).copy_(state[key])
        self.rng.set_state(state["rng"])
        self.mined, self.found = int(state["mined"]), int(state["found"])


def contact_push(scene: Scene, theta: np.ndarray, push_m: float) -> tuple[np.ndarray, ...]:
    """For postures (N, 6), radians: the deficit s = sum over contacts closer than ``push_m``
    (m) of (push_m - distance) (N,), and ds/dx in the *scaled* joints (N, 6), m per unit.

    MuJoCo's contacts of the margin model (robot-shelf and robot-floor pairs are reported up to
    ``ENV_MARGIN``, self pairs at contact); the distance of a contact between geoms 1 and 2 grows
    when body 2's point at the contact moves along the normal (geom 1 -> 2) and body 1's against
    it, so d(distance)/dq = n . (J_2 - J_1) with ``mj_jac``'s translational Jacobians (zero for
    the static shelf and floor)."""
    m, d = scene.model, scene.data
    thetas = np.atleast_2d(np.asarray(theta, dtype=float))
    dofs = np.array([m.jnt_dofadr[m.joint(name).id] for name in JOINT_NAMES])
    span = JOINT_UPPER - JOINT_LOWER
    deficit = np.zeros(len(thetas))
    grad = np.zeros((len(thetas), 6))
    jac1, jac2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i, q in enumerate(thetas):
        d.qpos[scene.joint_qpos] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_collision(m, d)
        for k in range(d.ncon):
            con = d.contact[k]
            if con.dist >= push_m:
                continue
            normal = con.frame[:3]
            mujoco.mj_jac(m, d, jac1, None, con.pos, m.geom_bodyid[con.geom[0]])
            mujoco.mj_jac(m, d, jac2, None, con.pos, m.geom_bodyid[con.geom[1]])
            deficit[i] += push_m - con.dist
            grad[i] -= normal @ (jac2 - jac1)[:, dofs]  # d(-distance)/dq
    return deficit, grad * span


@torch.no_grad()
def mine(
    buffer: HardNegatives,
    generator: torch.nn.Module,
    encoder: torch.nn.Module,
    gates_g: list[torch.Tensor],
    gates_e: list[torch.Tensor],
    columns: torch.Tensor,
    endpoints: tuple[torch.Tensor, torch.Tensor],
    x_table: torch.Tensor,
    condition_of: list[Condition],
    scene: Scene,
    pairs: int,
    points: int,
    push_m: float = 0.0,
) -> dict[str, float]:
    """Check ``points`` interior codes on each of ``pairs`` latent lines per batch condition
    (``columns`` (K,), gates of the K images) and store the colliding ones; returns metrics.

    ``endpoints`` is the dataset's (table, counts) pool of region postures per column,
    ``x_table`` (N, 6) the scaled postures, ``condition_of[column]`` the shelf condition;
    ``push_m`` > 0 also stores each colliding posture's :func:`contact_push`."""
    table, counts = endpoints
    device = gates_g[0].device
    # eval mode: spectral norm's power iteration must not advance outside the optimiser steps
    modes = generator.training, encoder.training
    generator.eval()
    encoder.eval()
    t = torch.linspace(0.0, 1.0, points + 2)[1:-1]  # interior points (T,)
    checked = colliding = 0
    for k, column in enumerate(columns.tolist()):
        n = int(counts[column])
        a = table[column, (torch.rand(pairs, generator=buffer.rng) * n).long()]
        b = table[column, (torch.rand(pairs, generator=buffer.rng) * n).long()]
        index = torch.full((pairs,), k, dtype=torch.long, device=device)
        za = encoder.forward_features(x_table[a].to(device), gates_e, index).clamp(0, 1)
        zb = encoder.forward_features(x_table[b].to(device), gates_e, index).clamp(0, 1)
        z = (za[:, None] + t[None, :, None].to(device) * (zb - za)[:, None]).reshape(-1, 6)
        idx = torch.full((len(z),), k, dtype=torch.long, device=device)
        x = generator.forward_features(z, gates_g, idx).clamp(0, 1)  # (P*T, 6) scaled
        scene.set_condition(condition_of[column])
        theta = unscale_joints(x.double().cpu().numpy())
        result = scene.check(theta)
        hit = torch.from_numpy(np.asarray(result.collision, dtype=bool))
        checked += len(z)
        colliding += int(hit.sum())
        if hit.any():
            shelf = torch.from_numpy(np.asarray(result.shelf_collision, dtype=bool))[hit]
            deficit = grad = None
            if push_m > 0:
                s, g = contact_push(scene, theta[hit.numpy()], push_m)
                deficit, grad = torch.from_numpy(s).float(), torch.from_numpy(g).float()
            buffer.add(column, z[hit].cpu(), x[hit].cpu(), shelf, deficit, grad)
    generator.train(modes[0])
    encoder.train(modes[1])
    buffer.mined += checked
    buffer.found += colliding
    return {
        "hardneg/line_colliding_fraction": colliding / max(1, checked),
        "hardneg/buffer_fill": float(buffer.count.float().mean() / buffer.z.shape[1]),
    }
