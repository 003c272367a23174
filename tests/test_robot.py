import mujoco
import numpy as np

from binpick.controllers.ik import ArmIK
from binpick.sim.poses import rotation_angle, tool_down_pose
from binpick.sim.robot import ARM_JOINTS, HOME_QPOS, TCP_SITE, robot_model


def test_dh_kinematics_match_the_ur5e():
    """At zero angles the UR5e flange sits at x = a2 + a3, y = -(d4 + d6), z = d1 - d5 (base rotated 180 deg)."""
    m = robot_model()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    flange = d.site("flange").xpos
    np.testing.assert_allclose(flange, [0.425 + 0.3922, 0.1333 + 0.0996, 0.1625 - 0.0997], atol=1e-6)


def test_every_asset_steps_one_second_without_warnings(settled_scene):
    for model in (robot_model(), settled_scene.model):
        data = mujoco.MjData(model)
        if model.nkey:
            mujoco.mj_resetDataKeyframe(model, data, 0)
        for _ in range(int(1.0 / model.opt.timestep)):
            mujoco.mj_step(model, data)
        assert all(w.number == 0 for w in data.warning)
        assert np.all(np.isfinite(data.qpos))


def test_arm_reaches_random_poses_within_2mm_and_1deg():
    """20 random reachable tool poses: IK, then the position servos in physics, hold the pose."""
    rng = np.random.default_rng(0)
    ik = ArmIK()
    model = robot_model()
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in ARM_JOINTS]
    act = [model.actuator(j).id for j in ARM_JOINTS]
    for _ in range(20):
        p = np.array([rng.uniform(0.3, 0.6), rng.uniform(-0.25, 0.25), rng.uniform(0.02, 0.35)])
        T_goal = tool_down_pose(p, rng.uniform(-np.pi / 2, np.pi / 2))
        q = HOME_QPOS.copy()
        path_ok = True
        T_home = ik.fk(q)
        for s in np.linspace(0, 1, 30)[1:]:  # walk there so the solution stays on one branch
            T = T_goal.copy()
            T[:3, 3] = T_home[:3, 3] + s * (T_goal[:3, 3] - T_home[:3, 3])
            res = ik.solve(T, q, q_posture=q)
            path_ok &= res.converged
            q = res.q
        assert path_ok
        mujoco.mj_resetData(model, data)
        data.qpos[qadr] = q
        data.ctrl[act] = q
        for _ in range(500):
            mujoco.mj_step(model, data)
        pos = data.site(TCP_SITE).xpos
        R = data.site(TCP_SITE).xmat.reshape(3, 3)
        assert np.linalg.norm(pos - p) < 0.002
        assert np.degrees(rotation_angle(R, T_goal[:3, :3])) < 1.0


def test_gripper_constants_match_the_mjcf():
    from binpick.sim.robot import GRIPPER_STROKE, PAD_GEOMS, PAD_SIZE_M

    m = robot_model()
    for name in PAD_GEOMS:
        half = m.geom(name).size
        np.testing.assert_allclose([2 * half[0], 2 * half[1]], PAD_SIZE_M)
    lo, hi = m.joint("left_finger").range
    assert 2 * (hi - lo) == GRIPPER_STROKE


def test_path_at_is_np_interp_of_every_joint():
    from binpick.controllers.motion import path_at

    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.integers(2, 30))
        s_grid, path = np.linspace(0.0, 1.0, n), rng.normal(size=(n, 6))
        s = np.concatenate([rng.uniform(-0.1, 1.1, 8), s_grid, [0.0, 1.0]])
        want = np.stack([np.interp(s, s_grid, path[:, j]) for j in range(6)], axis=1)
        assert np.array_equal(path_at(s, s_grid, path), want)
