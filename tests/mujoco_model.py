"""Load a URDF into MuJoCo exactly as SPIN reads it, for the cross-checks.

MuJoCo's URDF importer adds things SPIN's model does not have; each is switched off here:

- ``fusestatic="false"``: keep every link as its own body (otherwise fixed links fuse).
- ``inertiafromgeom="false"``, ``balanceinertia="false"``, ``boundmass/boundinertia="0"``:
  take the ``<inertial>`` elements as written, never from geometry or adjusted.
- ``discardvisual="true"``; geoms that name mesh files are removed from MuJoCo's copy (their
  files need not exist, as in SPIN), which does not change any inertia.
- armature, damping and friction loss are zeroed after loading (URDF ``<dynamics>`` becomes
  MuJoCo damping, which SPIN's bias forces do not contain).
- contacts, joint limits and equality constraints (``<mimic>``) are disabled, so ``qacc``
  equals the unconstrained ``qacc_smooth``.
"""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import numpy as np

COMPILER = (
    '<mujoco><compiler fusestatic="false" inertiafromgeom="false" balanceinertia="false" '
    'boundmass="0" boundinertia="0" discardvisual="true" angle="radian"/></mujoco>'
)


def mujoco_xml(urdf_text: str) -> str:
    """The URDF with MuJoCo's compiler options injected and mesh geometry removed."""
    # Elements may carry attributes (`<collision name="...">`, as franka_description's do).
    text = re.sub(
        r"<(collision|visual)\b[^>]*>(?:(?!</\1>).)*<mesh(?:(?!</\1>).)*</\1>", "", urdf_text, flags=re.S
    )
    head = re.search(r"<robot\b[^>]*>", text)
    assert head, "no <robot> element"
    return text[: head.end()] + COMPILER + text[head.end():]


class MjRobot:
    """A MuJoCo model of a URDF with SPIN's dof order for conversions."""

    def __init__(self, urdf: Path, joint_names: list[str]):
        self.model = mujoco.MjModel.from_xml_string(mujoco_xml(urdf.read_text()))
        m = self.model
        m.dof_armature[:] = 0.0
        m.dof_damping[:] = 0.0
        m.dof_frictionloss[:] = 0.0
        m.opt.disableflags |= (
            mujoco.mjtDisableBit.mjDSBL_CONTACT
            | mujoco.mjtDisableBit.mjDSBL_LIMIT
            | mujoco.mjtDisableBit.mjDSBL_EQUALITY
        )
        self.data = mujoco.MjData(m)
        assert m.nq == m.nv == len(joint_names), (m.nq, m.nv, joint_names)
        # perm[i] = MuJoCo dof index of SPIN's dof i.
        self.perm = np.array([m.joint(name).dofadr[0] for name in joint_names])
        assert sorted(self.perm) == list(range(m.nv))

    def set_state(self, q, qd=None, tau=None):
        d = self.data
        d.qpos[self.perm] = q
        d.qvel[self.perm] = 0.0 if qd is None else qd
        d.qfrc_applied[self.perm] = 0.0 if tau is None else tau
        mujoco.mj_forward(self.model, d)

    def body(self, link: str) -> int:
        return self.model.body(link).id

    def pose(self, link: str) -> np.ndarray:
        b = self.body(link)
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[b].reshape(3, 3)
        T[:3, 3] = self.data.xpos[b]
        return T

    def jacobian(self, link: str, point_world: np.ndarray) -> np.ndarray:
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, jacp, jacr, point_world, self.body(link))
        return np.vstack([jacp, jacr])[:, self.perm]

    def jacobian_dot(self, link: str, point_world: np.ndarray) -> np.ndarray:
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        mujoco.mj_jacDot(self.model, self.data, jacp, jacr, point_world, self.body(link))
        return np.vstack([jacp, jacr])[:, self.perm]

    def mass_matrix(self) -> np.ndarray:
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[np.ix_(self.perm, self.perm)]

    def to_spin(self, v: np.ndarray) -> np.ndarray:
        return np.asarray(v)[self.perm].copy()
