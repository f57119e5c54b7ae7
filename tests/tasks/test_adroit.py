import numpy as np
import pytest
from dm_control import mjcf

from synergy_suite.tasks import adroit
from synergy_suite import tasks
from tests.conftest import hold_action


@pytest.fixture(scope="module")
def hand_physics():
    hand = adroit.AdroitHand()
    return hand, mjcf.Physics.from_mjcf_model(hand.mjcf_model)


def test_actuators_in_dapg_order_and_groups(hand_physics):
    hand, _ = hand_physics
    names = [a.name for a in hand.actuators]
    assert len(names) == 30
    assert names[:6] == ["A_ARTx", "A_ARTy", "A_ARTz", "A_ARRx", "A_ARRy", "A_ARRz"]
    assert names[6:8] == ["A_WRJ1", "A_WRJ0"]
    assert names[8:12] == ["A_FFJ3", "A_FFJ2", "A_FFJ1", "A_FFJ0"]
    assert names[20:25] == ["A_LFJ4", "A_LFJ3", "A_LFJ2", "A_LFJ1", "A_LFJ0"]
    assert names[-5:] == ["A_THJ4", "A_THJ3", "A_THJ2", "A_THJ1", "A_THJ0"]
    assert (len(hand.arm_actuators), len(hand.wrist_actuators),
            len(hand.finger_actuators)) == (6, 2, 22)
    # Every actuator drives the joint of the same name.
    assert [a.joint.name for a in hand.actuators] == [j.name for j in hand.joints]


def test_joints_sites_and_sensors(hand_physics):
    hand, physics = hand_physics
    assert len(hand.joints) == 30 and len(hand.hand_joints) == 24
    assert [j.name for j in hand.arm_joints] == list(adroit.ARM_JOINTS)
    assert hand.palm_site.name == "S_grasp"
    assert [s.name for s in hand.fingertip_sites] == list(adroit.FINGERTIP_SITES)
    assert len(hand.touch_sensors) == 21
    assert all(s.tag == "touch" for s in hand.touch_sensors)
    assert physics.model.nu == 30


def test_gains_as_dapg(hand_physics):
    hand, physics = hand_physics
    gains = physics.bind(hand.actuators).gainprm[:, 0]
    biases = physics.bind(hand.actuators).biasprm[:, :3]
    np.testing.assert_array_equal(gains[:6], 500)
    np.testing.assert_array_equal(biases[:6], [[0, -200, 0]] * 6)
    np.testing.assert_array_equal(gains[6:8], 10)
    np.testing.assert_array_equal(biases[6:8], [[0, -10, 0]] * 2)
    np.testing.assert_array_equal(gains[8:], 1)
    np.testing.assert_array_equal(biases[8:], [[0, -1, 0]] * 22)
    ranges = hand.control_ranges(physics)
    np.testing.assert_allclose(ranges[0], [-0.25, 0.25])
    np.testing.assert_allclose(ranges[6], [-0.524, 0.175])
    np.testing.assert_allclose(ranges[7], [-0.79, 0.61])


def test_observables_have_the_right_shapes():
    env = tasks.load("relocate_apple", seed=0)
    observables = env.task.hand.observables
    for name in ("joint_velocities", "touch", "palm_position", "fingertip_positions"):
        getattr(observables, name).enabled = True
    timestep = env.reset()
    obs = timestep.observation
    assert obs["adroit/joint_positions"].shape == (30,)
    assert obs["adroit/joint_velocities"].shape == (30,)
    assert obs["adroit/touch"].shape == (21,)
    assert obs["adroit/palm_position"].shape == (3,)
    assert obs["adroit/fingertip_positions"].shape == (5, 3)
    np.testing.assert_allclose(obs["adroit/palm_position"],
                               env.physics.named.data.site_xpos["adroit/S_grasp"])


def test_touch_sensors_feel_the_table_and_the_joints_move():
    """Pitching the open hand down (ARRx) presses its fingertips on the table.

    The home pose is the lowest ARTy (its range 0..0.2 only lifts the hand), so
    the hand reaches the table by pitching the forearm, as in DAPG's scene.
    """
    env = tasks.load("relocate_hammer", seed=0, object_x_range=(0.15, 0.15),
                     object_y_range=(0.3, 0.3))  # object out of the way
    env.task.hand.observables.touch.enabled = True
    timestep = env.reset()
    assert not timestep.observation["adroit/touch"].any()  # nothing touched at home
    action = hold_action(env)
    action[3] = 0.5  # ARRx command 0.375 rad: pitch forward into the table
    for _ in range(100):
        timestep = env.step(action)
    touch = timestep.observation["adroit/touch"]
    fingertips = touch[:5]  # Tch_fftip, mftip, rftip, lftip, thtip
    assert fingertips.sum() > 1.0, touch  # newtons
    assert env.physics.named.data.site_xpos["adroit/S_grasp"][2] < 0.05
    assert timestep.observation["adroit/joint_positions"][3] > 0.3


def test_missing_asset_package_gives_a_clear_error(monkeypatch):
    monkeypatch.setattr(adroit, "_ASSET_PACKAGE", "no_such_package_for_adroit")
    with pytest.raises(FileNotFoundError, match="install gymnasium-robotics"):
        adroit.asset_dir()


def test_arm_joints_settle_at_two_and_a_half_times_the_command():
    """DAPG's arm servos have gain 500 but bias -200: equilibrium q = 2.5 ctrl."""
    env = tasks.load("relocate_apple", seed=0, object_x_range=(0.15, 0.15),
                     object_y_range=(0.3, 0.3), time_limit=400)
    env.reset()
    action = hold_action(env)
    action[0] = 0.2  # ARTx: ctrl 0.05 m sideways, nothing in the way
    for _ in range(400):  # 4 s: the arm takes about 3 s to settle
        env.step(action)
    assert env.physics.data.ctrl[0] == pytest.approx(0.05)
    assert env.physics.data.qpos[0] == pytest.approx(0.125, abs=0.002)
