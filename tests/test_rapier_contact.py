"""Contact in the rapier backend against MuJoCo: a box dropped on the table comes to rest at
the same height.

The same box (5 × 5 × 10 cm, 0.3 kg, friction 0.8) starts 4 cm above the table in both
engines and falls for 1.5 s at 1 kHz. At rest its centre sits at half its height above the
table, less each engine's contact penetration: rapier keeps it within its allowed linear
error (≈ 1 mm at the default length unit), MuJoCo's soft contact (default solref 0.02 s,
solimp 0.9–0.95) sinks it by m g / k ≈ 1e-4 m. The issue's bar is 1 mm; both are also held to
2 mm of the ideal 0.05 m.
"""

import mujoco
import numpy as np

import spin_sa
from conftest import REPO

BOX_MJCF = """
<mujoco>
  <option timestep="0.001"/>
  <worldbody>
    <geom type="plane" size="2 2 0.1" friction="0.8 0.005 0.0001"/>
    <body pos="0.5 0.3 0.09">
      <freejoint/>
      <geom type="box" size="0.025 0.025 0.05" mass="0.3" friction="0.8 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_a_dropped_box_rests_at_the_same_height_as_in_mujoco(tmp_path):
    scene_file = tmp_path / "drop.toml"
    scene_file.write_text(
        f'name = "drop"\nrobot = "{REPO / "robots" / "panda.toml"}"\n'
        "start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.035, 0.035]\n\n"
        '[[obstacle]]\nname = "table"\nshape = "halfspace"\nnormal = [0, 0, 1]\n\n'
        '[[target]]\nname = "box"\nxyz = [0.5, 0.3, 0.07]\nrpy = [3.141592653589793, 0, 0]\n'
        'object = { shape = "box", size = [0.05, 0.05, 0.1], xyz = [0, 0, -0.02] }\n'
        "object_mass = 0.3\nobject_friction = 0.8\n"
    )
    scene = spin_sa.Scene.load(scene_file)
    sim = spin_sa.Sim(scene, backend="rapier", dt=1e-3)
    hold = np.zeros(scene.robot.dof)
    for _ in range(1500):
        sim.step(hold)
    (position, _rotation) = sim.object_poses()["box"]
    z_rapier = position[2]

    m = mujoco.MjModel.from_xml_string(BOX_MJCF)
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    z_mujoco = d.qpos[2]
    print(f"box at rest: rapier z = {z_rapier:.5f} m, MuJoCo z = {z_mujoco:.5f} m, difference {abs(z_rapier - z_mujoco) * 1e3:.2f} mm")
    assert abs(z_rapier - z_mujoco) < 1e-3
    assert abs(z_rapier - 0.05) < 2e-3 and abs(z_mujoco - 0.05) < 2e-3


def test_the_arm_pushing_a_box_moves_it_the_same_way_in_both_engines(tmp_path):
    """The hand sweeps sideways (joint 1 servoed to turn at 0.3 rad/s, the other joints held)
    into a box standing on a small table beside it, in both engines under the same joint
    servo through computed torque from SPIN's model.

    Contact models differ (rapier: rigid contacts within ~1 mm; MuJoCo: soft contacts, here
    with the box's inertia from its geometry), so the box's paths are not expected to match
    point for point; what a user sees must agree: the box is pushed the same way (+y,
    tangential to the sweep) by a similar distance. Measured: 8.1 cm in rapier, 8.4 cm in
    MuJoCo, direction cosine 0.999; they differ in the sideways drift (x: +0.1 cm vs −0.3 cm).
    """
    import re

    from mujoco_model import mujoco_xml

    table_z = 0.44
    box = np.array([0.26, 0.18, table_z + 0.05])
    scene_file = tmp_path / "push.toml"
    scene_file.write_text(
        f'name = "push"\nrobot = "{REPO / "robots" / "panda.toml"}"\n'
        "start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.035, 0.035]\n\n"
        f'[[obstacle]]\nname = "table"\nshape = "box"\nsize = [0.3, 0.4, 0.02]\nxyz = [0.3, 0.2, {table_z - 0.01}]\n\n'
        f'[[target]]\nname = "box"\nxyz = [{box[0]}, {box[1]}, {box[2]}]\nrpy = [3.141592653589793, 0, 0]\n'
        'object = { shape = "box", size = [0.06, 0.06, 0.1] }\nobject_mass = 0.3\nobject_friction = 0.8\n'
    )
    scene = spin_sa.Scene.load(scene_file)
    robot = scene.robot
    start = np.array(scene.start)

    def servo(t, q, qd):
        """Joint 1 follows a 0.3 s ramp to 0.3 rad/s; the others hold the start."""
        q_ref, qd_ref = start.copy(), np.zeros_like(start)
        q_ref[0] = 0.5 * t * t if t < 0.3 else 0.045 + 0.3 * (t - 0.3)
        qd_ref[0] = t if t < 0.3 else 0.3
        return 400.0 * (q_ref - q) + 40.0 * (qd_ref - qd)

    steps = 1750
    sim = spin_sa.Sim(scene, backend="rapier", dt=1e-3)
    for k in range(steps):
        sim.step(servo(k * 1e-3, sim.q, sim.qd))
    moved_rapier = sim.object_poses()["box"][0] - box

    # MuJoCo: the arm from the same URDF (mujoco_model's import), written out as MJCF so the
    # table and a free box can be added; the arm touches the box only.
    urdf_model = mujoco.MjModel.from_xml_string(mujoco_xml((REPO / "robots" / "panda.urdf").read_text()))
    path = tmp_path / "panda.xml"
    mujoco.mj_saveLastXML(str(path), urdf_model)
    xml = re.sub(r'inertiafromgeom="false"', 'inertiafromgeom="auto"', path.read_text())
    extra = (
        f'<geom name="table" type="box" size="0.15 0.2 0.01" pos="0.3 0.2 {table_z - 0.01}" friction="0.8 0.005 0.0001"/>'
        f'<body name="box" pos="{box[0]} {box[1]} {box[2]}"><freejoint name="box_free"/>'
        '<geom type="box" size="0.03 0.03 0.05" mass="0.3" friction="0.8 0.005 0.0001"/></body>'
    )
    end = xml.rindex("</worldbody>")
    m = mujoco.MjModel.from_xml_string(xml[:end] + extra + xml[end:])
    box_id = m.body("box").id
    for g in range(m.ngeom):
        b = m.geom_bodyid[g]
        if b == box_id:
            m.geom_contype[g], m.geom_conaffinity[g] = 1, 3
        elif b == 0:
            m.geom_contype[g], m.geom_conaffinity[g] = 1, 1
        else:  # the arm: touches the box, not itself or the table
            m.geom_contype[g], m.geom_conaffinity[g] = 2, 0
    m.dof_armature[:] = 0.0
    m.dof_damping[:] = 0.0
    m.dof_frictionloss[:] = 0.0
    m.opt.timestep = 1e-3
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT | mujoco.mjtDisableBit.mjDSBL_EQUALITY
    d = mujoco.MjData(m)
    dof = np.array([m.joint(name).dofadr[0] for name in robot.joint_names])
    qpos = np.array([m.joint(name).qposadr[0] for name in robot.joint_names])
    d.qpos[qpos] = start
    mujoco.mj_forward(m, d)
    for k in range(steps):
        q, qd = d.qpos[qpos].copy(), d.qvel[dof].copy()
        d.qfrc_applied[dof] = robot.mass_matrix(q) @ servo(k * 1e-3, q, qd) + robot.bias_forces(q, qd)
        mujoco.mj_step(m, d)
    moved_mujoco = d.xpos[box_id] - box

    a, b = moved_rapier[:2], moved_mujoco[:2]
    cos = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    print(
        f"box pushed: rapier {a.round(4)} m, MuJoCo {b.round(4)} m, "
        f"direction cosine {cos:.3f}, distance ratio {np.linalg.norm(a) / np.linalg.norm(b):.2f}"
    )
    assert np.linalg.norm(a) > 0.05 and np.linalg.norm(b) > 0.05
    assert a[1] > 0 and b[1] > 0
    assert cos > 0.9
    assert 0.5 < np.linalg.norm(a) / np.linalg.norm(b) < 2.0


def test_the_grasp_command_closes_both_fingers_together_through_the_bridge(tmp_path):
    # Nothing between the fingers: the hand closes at its 5 cm/s to its closed stop, the
    # mimic finger with its leader, and lifts nothing.
    scene_file = tmp_path / "free.toml"
    scene_file.write_text(
        f'name = "free"\nrobot = "{REPO / "robots" / "panda.toml"}"\n'
        "start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.039, 0.039]\n\n"
        '[[target]]\nname = "t"\nxyz = [0.5, 0.0, 0.4]\nrpy = [3.141592653589793, 0, 0]\n'
    )
    scene = spin_sa.Scene.load(scene_file)
    sim = spin_sa.Sim(scene, backend="rapier", dt=1e-3)
    hold = np.zeros(scene.robot.dof)
    sim.set_grasp(True)
    widths = []
    for k in range(1000):
        sim.step(hold)
        if k in (199, 999):
            widths.append((sim.q[7], sim.q[8]))
    (a0, b0), (a1, b1) = widths
    print(f"fingers after 0.2 s: {a0:.4f} {b0:.4f} m; after 1 s: {a1:.4f} {b1:.4f} m")
    # 0.2 s at 5 cm/s: 1 cm closed of the 3.9 cm (the motor's lag at its 1e4 N s/m: < 1 mm).
    assert abs(a0 - 0.029) < 1e-3 and abs(b0 - a0) < 2e-4
    # At the closed stop (joint limit 0) within the limit constraint's slack.
    assert abs(a1) < 1e-3 and abs(b1) < 1e-3
    assert sim.lifted() == []
    assert sim.contact_points().shape[1] == 3
