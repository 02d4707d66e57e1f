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

import spin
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
    scene = spin.Scene.load(scene_file)
    sim = spin.Sim(scene, backend="rapier", dt=1e-3)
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
