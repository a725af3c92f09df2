from __future__ import annotations

import numpy as np
import pytest

from protocol.spaces import STATE_DIM
from sim.env import STAND_ACTION, EnvConfig, Go1Env
from sim.randomization import Dynamics, DynamicsRanges, sample_dynamics


@pytest.fixture(scope="module")
def env() -> Go1Env:
    return Go1Env(EnvConfig())


def test_standing_holds_height(env: Go1Env) -> None:
    obs = env.reset(seed=0)
    assert obs.state.shape == (STATE_DIM,) and obs.state.dtype == np.float32
    for _ in range(100):
        obs = env.step(STAND_ACTION)
    assert not obs.fallen
    assert obs.base_height > 0.24
    assert np.abs(obs.roll_pitch).max() < 0.03
    assert obs.foot_contacts.all()
    np.testing.assert_allclose(obs.state[24:27], [0, 0, -1], atol=0.03)  # projected gravity
    assert obs.tick == 100 and obs.time == pytest.approx(2.0)


def test_reset_is_deterministic_with_noise(env: Go1Env) -> None:
    dyn = sample_dynamics(np.random.default_rng(3))
    runs = []
    for _ in range(2):
        obs = env.reset(seed=5, dynamics=dyn)
        states = [obs.state]
        for _ in range(10):
            states.append(env.step(STAND_ACTION).state)
        runs.append(np.stack(states))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_payload_and_friction_are_applied_and_undone(env: Go1Env) -> None:
    trunk = env.model.body("trunk").id
    env.reset(seed=0, dynamics=Dynamics(payload=1.5, friction=0.4))
    assert env.model.body_mass[trunk] == pytest.approx(5.204 + 1.5)
    assert env.model.geom("FR_foot").friction[0] == pytest.approx(0.4)
    env.reset(seed=0)
    assert env.model.body_mass[trunk] == pytest.approx(5.204)


def test_bad_inputs_raise() -> None:
    with pytest.raises(ValueError, match="control_dt"):
        EnvConfig(control_dt=0.003)
    with pytest.raises(ValueError, match="friction"):
        Dynamics(friction=0.0)
    with pytest.raises(ValueError, match="gain_scale"):
        DynamicsRanges(gain_scale=(1.2, 0.8))
    env = Go1Env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros(3))


def test_sampled_dynamics_in_ranges() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        d = sample_dynamics(rng)
        assert 0.8 <= d.kp_scale <= 1.2 and 0.0 <= d.payload <= 1.5 and 0.4 <= d.friction <= 1.2
    assert len(d.to_array()) == len(Dynamics.field_names())


def test_joint_and_contact_randomization_reach_the_model() -> None:
    env = Go1Env()
    dofs = env._qvel_idx
    feet = env._foot_geoms
    base = (
        env.model.dof_damping[dofs].copy(),
        env.model.dof_armature[dofs].copy(),
        env.model.dof_frictionloss[dofs].copy(),
        env.model.geom_solref[feet, 0].copy(),
    )
    dyn = Dynamics(
        joint_damping_scale=3.0,
        armature_scale=2.0,
        frictionloss_scale=0.0,
        contact_timeconst_scale=3.5,
    )
    env.reset(seed=0, dynamics=dyn)
    np.testing.assert_allclose(env.model.dof_damping[dofs], 3.0 * base[0])
    np.testing.assert_allclose(env.model.dof_armature[dofs], 2.0 * base[1])
    np.testing.assert_allclose(env.model.dof_frictionloss[dofs], 0.0)
    np.testing.assert_allclose(env.model.geom_solref[feet, 0], 3.5 * base[3])
    # Softer contacts sink the standing robot; the nominal reset restores every value.
    sunk = env.data.qpos[2]
    env.reset(seed=0)
    assert env.data.qpos[2] > sunk + 0.005
    np.testing.assert_allclose(env.model.dof_damping[dofs], base[0])
    np.testing.assert_allclose(env.model.geom_solref[feet, 0], base[3])
    with pytest.raises(ValueError, match="contact_timeconst_scale"):
        Dynamics(contact_timeconst_scale=0.0)


def test_another_description_keeps_its_own_joint_and_contact_values() -> None:
    """Every caller (eval, transitions, the robot client) gets the same rule from the simulator:
    a randomized draw on another MJCF changes its gains, payload and friction, never its joint
    and contact values, and `env.dynamics` says what was applied."""
    from sim import constants as consts

    variant = Go1Env(
        EnvConfig(model_path=str(consts.MODEL_XML.parent / "go1_variant_damped_soft.xml"))
    )
    assert not variant.config.is_project_description and EnvConfig().is_project_description
    dofs, feet = variant._qvel_idx, variant._foot_geoms
    own = (variant.model.dof_damping[dofs].copy(), variant.model.geom_solref[feet, 0].copy())
    dyn = Dynamics(joint_damping_scale=3.0, contact_timeconst_scale=2.0, kp_scale=1.1, friction=0.5)
    variant.reset(seed=0, dynamics=dyn)
    np.testing.assert_allclose(variant.model.dof_damping[dofs], own[0])
    np.testing.assert_allclose(variant.model.geom_solref[feet, 0], own[1])
    assert variant.dynamics == dyn.with_description_values()
    assert variant.kp == pytest.approx(1.1 * variant.config.kp)
    np.testing.assert_allclose(variant.model.geom_friction[feet, 0], 0.5)


def test_ou_noise_has_its_stationary_std_and_correlation() -> None:
    from sim.randomization import ou_noise_step

    rng = np.random.default_rng(0)
    std, decay = 0.05, float(np.exp(-0.02 / 0.1))
    x = std * rng.standard_normal(2000)
    series = []
    for _ in range(400):
        x = ou_noise_step(x, std, decay, rng)
        series.append(x)
    s = np.stack(series)  # (time, chains)
    assert s.std() == pytest.approx(std, rel=0.03)
    lag1 = np.mean(s[1:] * s[:-1]) / np.mean(s * s)
    assert lag1 == pytest.approx(decay, abs=0.01)
    with pytest.raises(ValueError, match="decay"):
        ou_noise_step(x, std, 1.0, rng)


def test_action_noise_perturbs_the_applied_targets_only_when_drawn(env: Go1Env) -> None:
    base = sample_dynamics(np.random.default_rng(3), DynamicsRanges(kick_probability=0.0))
    assert base.action_noise_std == 0.0  # off by default, as in evaluation
    noisy = sample_dynamics(
        np.random.default_rng(3), DynamicsRanges(kick_probability=0.0, action_noise_probability=1)
    )
    assert 0.02 <= noisy.action_noise_std <= 0.08

    def applied_minus_commanded(dyn: Dynamics) -> np.ndarray:
        env.reset(seed=1, dynamics=dyn)
        diffs = []
        for _ in range(100):
            env.step(STAND_ACTION)
            diffs.append(env.previous_action - STAND_ACTION)
        return np.stack(diffs)

    np.testing.assert_array_equal(applied_minus_commanded(base), 0.0)
    diffs = applied_minus_commanded(base.replace(action_noise_std=0.05))
    assert diffs.std() == pytest.approx(0.05, rel=0.3)
    assert np.mean(diffs[1:] * diffs[:-1]) / np.mean(diffs * diffs) > 0.6  # time-correlated
    with pytest.raises(ValueError, match="action_noise_probability"):
        DynamicsRanges(action_noise_probability=1.5)
