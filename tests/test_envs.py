"""The Gymnasium environments (pendubot.envs): API, rewards, termination, vector env, README."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import pendubot as pb  # noqa: E402
import pendubot.envs  # noqa: E402,F401  (registers the ids)
from pendubot.envs import ENV_IDS, Q1_BAND  # noqa: E402

IDS = list(ENV_IDS)
T = 0.01  # default control period [s]


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_reset_and_step_shapes_and_dtypes(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=0)
    n = 9 if env_id.endswith("Track-v0") else 6
    assert obs.shape == (n,) and obs.dtype == np.float32
    assert env.observation_space.contains(obs)
    obs, r, term, trunc, info = env.step(np.array([0.5], dtype=np.float32))
    assert obs.shape == (n,) and obs.dtype == np.float32
    assert isinstance(r, float) and isinstance(term, bool) and isinstance(trunc, bool)
    assert info["t"] == pytest.approx(T) and info["tau"] == pytest.approx(0.5)
    q1, q2, v1, v2 = env.unwrapped.state
    np.testing.assert_allclose(obs[:6], [math.cos(q1), math.sin(q1), math.cos(q2),
                                         math.sin(q2), v1, v2], rtol=1e-6, atol=1e-6)


def test_registered_time_limits():
    limits = {i: gym.spec(i).max_episode_steps for i in IDS}
    assert limits == {"pendubot/Track-v0": 2000, "pendubot/Balance-v0": 500,
                      "pendubot/SwingUp-v0": 1000}


def test_step_integrates_eq2_with_the_torque_held():
    """One 10 ms step equals a tight solve_ivp of the model's eq. (2) with the torque held."""
    plant = pb.Pendubot()
    x0 = np.array([1.2, -0.3, 0.5, -1.0])
    env = gym.make("pendubot/SwingUp-v0")
    env.reset(seed=0, options={"initial_state": x0})
    env.step(np.array([1.5]))
    sol = scipy.integrate.solve_ivp(lambda t, x: plant.dynamics(x, 1.5), (0.0, T), x0,
                                    rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(env.unwrapped.state, sol.y[:, -1], atol=1e-8)


def test_track_reward_equals_its_formula():
    env = gym.make("pendubot/Track-v0")
    x0 = [math.pi / 2 + 0.1, 0.2, 0.3, -0.4]
    env.reset(seed=0, options={"initial_state": x0})
    u = 2.0
    obs, r, term, _, _ = env.step(np.array([u]))
    q1, q2, v1, v2 = env.unwrapped.state
    y_ref = math.sin(2 * math.pi * T / 5)
    assert obs[6] == pytest.approx(y_ref, abs=1e-7)
    assert obs[7] == pytest.approx(math.sin(2 * math.pi * T / 5), abs=1e-7)
    assert obs[8] == pytest.approx(math.cos(2 * math.pi * T / 5), abs=1e-7)
    expected = -abs(q2 - y_ref) - 1e-3 * u ** 2 - 1e-4 * (v1 ** 2 + v2 ** 2)
    assert not term
    assert r == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_track_reference_option():
    env = gym.make("pendubot/Track-v0")
    env.reset(seed=0, options={"reference": {"amplitude": 0.5, "omega": 2.0}})
    for _ in range(3):
        obs, *_ = env.step(np.array([0.0]))
    assert obs[6] == pytest.approx(0.5 * math.sin(2.0 * 3 * T), abs=1e-7)
    env.reset(seed=0, options={"reference": pb.Exosystem.sine(amplitude=0.2)})
    obs, *_ = env.step(np.array([0.0]))
    assert obs[6] == pytest.approx(0.2 * math.sin(2 * math.pi / 5 * T), abs=1e-7)


def test_balance_reward_equals_its_formula():
    env = gym.make("pendubot/Balance-v0")
    env.reset(seed=0, options={"initial_state": [math.pi / 2 - 0.05, 0.04, 0.2, -0.1]})
    u = -1.0
    _, r, term, _, _ = env.step(np.array([u]))
    q1, q2, v1, v2 = env.unwrapped.state
    e1, e2 = _wrap(q1 - math.pi / 2), _wrap(q2)
    expected = -(e1 ** 2 + e2 ** 2 + 0.1 * v1 ** 2 + 0.1 * v2 ** 2 + 0.01 * u ** 2)
    assert not term
    assert r == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_swingup_reward_equals_its_formula_and_starts_hanging():
    env = gym.make("pendubot/SwingUp-v0")
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(env.unwrapped.state, [-math.pi / 2, 0.0, 0.0, 0.0])
    u = 3.0
    _, r, term, _, info = env.step(np.array([u]))
    q1, q2, v1, v2 = env.unwrapped.state
    p = pb.PendubotParams()
    l2 = 2 * p.lc2
    y_tip = p.l1 * math.sin(q1) + l2 * math.sin(q1 + q2)
    expected = y_tip / (p.l1 + l2) - 1e-3 * u ** 2 - 1e-4 * (v1 ** 2 + v2 ** 2)
    assert not term and not info["is_success"]
    assert r == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert r < -0.9  # hanging: the tip is near its lowest


def test_swingup_success_after_one_second_held_upright():
    env = gym.make("pendubot/SwingUp-v0")
    env.reset(seed=0, options={"initial_state": np.array(pb.model.NAMED_STATES["upright"])})
    flags = [env.step(np.array([0.0]))[4]["is_success"] for _ in range(101)]
    assert not any(flags[:99]) and all(flags[99:])


def test_track_band_is_the_ts_memberships_support():
    a = pb.TSFuzzyRegulator.paper().breakpoints
    assert Q1_BAND == pytest.approx((a[0], a[-1]))


@pytest.mark.parametrize("edge, speed", [(1, 5.0), (0, -5.0)])
def test_track_terminates_when_q1_leaves_the_band(edge, speed):
    env = gym.make("pendubot/Track-v0")
    q1 = Q1_BAND[edge] - math.copysign(0.01, speed)
    env.reset(seed=0, options={"initial_state": [q1, 0.0, speed, 0.0]})
    _, r, term, trunc, info = env.step(np.array([0.0]))
    q1_new = env.unwrapped.state[0]
    assert not (Q1_BAND[0] <= q1_new <= Q1_BAND[1])
    assert term and not trunc and not info["diverged"]
    assert r < -1000.0  # the termination penalty
    # inside the band, the same start moving inwards does not terminate
    env.reset(seed=0, options={"initial_state": [q1, 0.0, -speed, 0.0]})
    assert not env.step(np.array([0.0]))[2]


def test_divergence_terminates_with_a_finite_observation():
    env = gym.make("pendubot/SwingUp-v0", torque_limit=1e6)
    env.reset(seed=0)
    obs, r, term, _, info = env.step(np.array([1e6]))
    assert term and info["diverged"]
    assert np.all(np.isfinite(obs))
    assert np.all(np.abs(env.unwrapped.state[2:]) <= 1e3)


def test_actions_are_clipped_to_the_torque_limit():
    env = gym.make("pendubot/Balance-v0")
    space = env.action_space
    assert space.shape == (1,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, [-5.0])
    np.testing.assert_array_equal(space.high, [5.0])
    env.reset(seed=1)
    obs_big, _, _, _, info = env.step(np.array([100.0]))
    assert info["tau"] == 5.0
    env.reset(seed=1)
    obs_lim, *_ = env.step(np.array([5.0]))
    np.testing.assert_array_equal(obs_big, obs_lim)
    env2 = gym.make("pendubot/Balance-v0", torque_limit=2.0)
    assert env2.action_space.high[0] == 2.0


def test_param_spread_draws_from_the_seed():
    env = gym.make("pendubot/Balance-v0")
    nominal = pb.PendubotParams()
    env.reset(seed=5, options={"param_spread": 0.1})
    p1 = env.unwrapped.params
    env.reset(seed=5, options={"param_spread": 0.1})
    assert env.unwrapped.params == p1
    ratios = np.array(p1.as_array()) / nominal.as_array()
    assert np.all(np.abs(ratios - 1.0) <= 0.1 + 1e-12) and np.any(ratios != 1.0)
    assert ratios[-1] == 1.0  # g is not varied
    env.reset(seed=5)
    assert env.unwrapped.params == nominal


def test_seeding_is_reproducible():
    env = gym.make("pendubot/Balance-v0")
    a, _ = env.reset(seed=42)
    b, _ = env.reset(seed=42)
    c, _ = env.reset(seed=43)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("options, match", [
    ({"initial_sate": [0, 0, 0, 0]}, "initial_sate"),
    ({"initial_state": [0, 0, 0]}, "initial_state"),
    ({"initial_state": [0, 0, np.nan, 0]}, "finite"),
    ({"initial_state": [0, 0, 2e3, 0]}, "speeds"),
    ({"param_spread": 1.5}, "param_spread"),
    ({"param_spread": -0.1}, "param_spread"),
    ({"reference": {"amplitude": 1.0, "omega": -1.0}}, "omega"),
    ({"reference": {"amp": 1.0}}, "amp"),
    ("fast", "options"),
])
def test_bad_reset_options_raise_pendubot_error(options, match):
    env = gym.make("pendubot/Track-v0")
    with pytest.raises(pb.PendubotError, match=match):
        env.reset(seed=0, options=options)


def test_bad_settings_and_actions_raise_pendubot_error():
    with pytest.raises(pb.PendubotError, match="reference"):
        gym.make("pendubot/Balance-v0").reset(options={"reference": {"amplitude": 1.0}})
    with pytest.raises(pb.PendubotError, match="control_period"):
        gym.make("pendubot/Track-v0", control_period=0.0105)
    with pytest.raises(pb.PendubotError, match="method"):
        gym.make("pendubot/Track-v0", method="rk45")
    with pytest.raises(pb.PendubotError, match="torque_limit"):
        gym.make("pendubot/Track-v0", torque_limit=-1.0)
    with pytest.raises(pb.PendubotError, match="render_mode"):
        gym.make("pendubot/Track-v0", render_mode="video")
    with pytest.raises(pb.PendubotError, match="cost"):
        gym.make("pendubot/Track-v0", costs={"c_torque": 1.0})
    env = gym.make("pendubot/Track-v0")
    env.reset(seed=0)
    with pytest.raises(pb.PendubotError, match="finite"):
        env.step(np.array([np.nan]))
    with pytest.raises(pb.PendubotError, match="shape"):
        env.step(np.array([1.0, 2.0]))


def test_render_rgb_array():
    env = gym.make("pendubot/Track-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.min() < 100 and frame.max() == 255  # links drawn on white
    env.step(np.array([5.0]))
    for _ in range(20):
        env.step(np.array([5.0]))
    assert not np.array_equal(env.render(), frame)
    env.close()


# -- the vector environment ------------------------------------------------------------------
def test_make_vec_gives_the_compiled_vector_env():
    envs = gym.make_vec("pendubot/Track-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, pendubot.envs.TrackVectorEnv)
    assert envs.unwrapped.max_episode_steps == 2000
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert envs.single_observation_space.shape == (9,)
    assert envs.observation_space.shape == (3, 9)
    assert envs.action_space.shape == (3, 1)
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 9) and obs.dtype == np.float32
    obs, r, term, trunc, info = envs.step(np.zeros((3, 1), dtype=np.float32))
    assert obs.shape == (3, 9) and r.shape == (3,) and term.dtype == np.bool_
    assert trunc.dtype == np.bool_ and info["tau"].shape == (3,)


@pytest.mark.parametrize("env_id", ["pendubot/Balance-v0", "pendubot/Track-v0"])
def test_vector_env_equals_single_envs(env_id):
    """N sub-environments = N single environments seeded seed + i, with the same actions,
    each reset (without options) at the step after it ended (NEXT_STEP autoreset)."""
    n, steps, limit = 4, 120, 40
    kwargs = {"param_spread": 0.1, "init_noise": 0.2}
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                        max_episode_steps=limit, **kwargs)
    singles = [gym.make(env_id, max_episode_steps=limit, **kwargs) for _ in range(n)]
    obs_v, _ = envs.reset(seed=11)
    obs_s = [e.reset(seed=11 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(obs_v, np.array(obs_s))
    rng = np.random.default_rng(0)
    done = [False] * n
    n_done = 0
    for _ in range(steps):
        a = rng.uniform(-5, 5, size=(n, 1)).astype(np.float32)
        obs_v, r_v, term_v, trunc_v, _ = envs.step(a)
        for i, e in enumerate(singles):
            if done[i]:
                o, r, te, tr = e.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, _ = e.step(a[i])
            np.testing.assert_array_equal(obs_v[i], o)
            assert r_v[i] == r and term_v[i] == te and trunc_v[i] == tr
            done[i] = te or tr
            n_done += done[i]
    assert n_done >= n  # every sub-environment ended at least once


def test_vector_autoreset_is_next_step():
    envs = gym.make_vec("pendubot/Track-v0", num_envs=2, vectorization_mode="vector_entry_point")
    first, _ = envs.reset(seed=0)
    edge = [Q1_BAND[1] - 0.01, 0.0, 5.0, 0.0]
    envs.reset(seed=0, options={"initial_state": edge})
    _, r, term, trunc, _ = envs.step(np.zeros((2, 1)))
    assert term.tolist() == [True, True] and not trunc.any() and np.all(r < -1000)
    obs, r, term, trunc, info = envs.step(np.full((2, 1), 5.0))  # actions ignored
    np.testing.assert_array_equal(obs, first)  # the constructor's start, not the option's
    assert r.tolist() == [0.0, 0.0] and not term.any() and not trunc.any()
    assert info["t"].tolist() == [0.0, 0.0]
    np.testing.assert_array_equal(envs.unwrapped.states, np.tile(np.array(pb.model.NAMED_STATES["upright"]), (2, 1)))
    _, _, _, _, info = envs.step(np.zeros((2, 1)))
    assert info["t"] == pytest.approx([T, T])


def test_vector_truncation_at_max_episode_steps():
    envs = gym.make_vec("pendubot/SwingUp-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=3)
    envs.reset(seed=0)
    truncs = [envs.step(np.zeros((2, 1)))[3].tolist() for _ in range(5)]
    assert truncs == [[False, False], [False, False], [True, True], [False, False],
                      [False, False]]


def test_vector_bad_input_raises_pendubot_error():
    with pytest.raises(pb.PendubotError, match="num_envs"):
        pendubot.envs.TrackVectorEnv(num_envs=0)
    envs = pendubot.envs.TrackVectorEnv(num_envs=2)
    with pytest.raises(pb.PendubotError, match="reset"):
        envs.step(np.zeros((2, 1)))
    envs.reset(seed=0)
    with pytest.raises(pb.PendubotError, match="shape"):
        envs.step(np.zeros((3, 1)))
    with pytest.raises(pb.PendubotError, match="finite"):
        envs.step(np.array([[0.0], [np.inf]]))
    with pytest.raises(pb.PendubotError, match="param_spread"):
        envs.reset(options={"param_spread": 2.0})


# -- README ---------------------------------------------------------------------------------
def test_readme_gymnasium_section_runs():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("## Gymnasium", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "no python block in the README's Gymnasium section"
    for code in blocks:
        exec(compile(code, "README.md#gymnasium", "exec"), {})
