"""The native vector env: registration, bitwise equality with single envs, autoreset modes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from pmet.envs import PMETPushVectorEnv
from pmet.envs.push import info_from_core
from pmet.errors import InvalidArgumentError


def test_make_vec_uses_the_native_vector_env():
    envs = gym.make_vec("PMETPush-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs, PMETPushVectorEnv) and envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = envs.reset(seed=5)
    assert obs.shape == (3, 12) and obs.dtype == np.float32 and envs.observation_space.contains(obs)
    assert list(info["trial"]) == [1, 1, 1]


@pytest.mark.parametrize("threads", [1, 2])
def test_env_i_equals_a_single_env_with_the_same_seed(threads):
    n = 3
    envs = PMETPushVectorEnv(num_envs=n, num_threads=threads)
    obs, _ = envs.reset(seed=[7, 8, 9])
    single = [gym.make("PMETPush-v0") for _ in range(n)]
    for i, e in enumerate(single):
        assert e.reset(seed=7 + i)[0].tobytes() == obs[i].tobytes()
    rng = np.random.default_rng(0)
    done = np.zeros(n, bool)
    for _ in range(25):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, r, term, trunc, _ = envs.step(a)
        for i, e in enumerate(single):
            if done[i]:  # next-step autoreset: this step was the reset
                so, sr = e.reset()[0], 0.0
            else:
                so, sr, st, stt, _ = e.step(a[i])
            assert so.tobytes() == obs[i].tobytes() and sr == r[i]
            if not done[i]:
                assert (st, stt) == (term[i], trunc[i])
        done = term | trunc


def test_copy_false_hands_out_the_buffers_rust_writes():
    envs = PMETPushVectorEnv(num_envs=2, copy=False, max_episode_steps=3)
    obs0, _ = envs.reset(seed=3)
    snapshot = obs0.copy()
    obs1, r1, t1, *_ = envs.step(np.zeros((2, 2), np.float32))
    # the same preallocated arrays, written in place by the Rust batch
    assert obs1 is obs0 and np.shares_memory(obs1, envs._obs) and r1 is envs._rewards and t1 is envs._terminated
    assert not np.array_equal(obs1, snapshot)
    copied = PMETPushVectorEnv(num_envs=2, max_episode_steps=3)
    c0, _ = copied.reset(seed=3)
    c1, *_ = copied.step(np.zeros((2, 2), np.float32))
    assert c1 is not c0 and c1.tobytes() == obs1.tobytes() and c0.tobytes() == snapshot.tobytes()


def test_timings_account_for_the_rust_time():
    env = gym.make("PMETPush-v0")
    env.reset(seed=0)
    core = env.unwrapped
    core.clear_timings()
    import time

    t0 = time.perf_counter()
    for _ in range(5):
        env.step(np.array([0.1, 0.0], np.float32))
    wall = time.perf_counter() - t0
    t = core.timings()
    parts = [t[k] for k in ("rapier", "friction_and_tick", "push_other", "sensing", "fit", "task")]
    assert all(v >= 0 for v in parts) and t["rapier"] > 0 and t["fit"] > 0
    assert sum(parts) <= wall  # Rust time is part of the Python loop's wall time
    assert t["ticks"] > 0 and t["rapier_steps"] >= t["ticks"]
    # the bare rapier scene steps with its contact loaded throughout, and does not disturb the env
    before = core.get_state()
    wall, loaded = core._task.bench_rapier(500, 0.02)
    assert wall > 0 and loaded == 1.0
    a = env.step(np.array([0.3, 0.2], np.float32))[0]
    core.set_state(before)
    b = env.step(np.array([0.3, 0.2], np.float32))[0]
    assert a.tobytes() == b.tobytes()


def test_benchmark_sides_alternate_in_reversing_order(monkeypatch):
    from pmet.bench import env as bench_env

    # a fake clock: each side's chunk advances it by a known amount, its set-up and close by
    # amounts that must not be counted
    clock = [0.0]
    monkeypatch.setattr(bench_env.time, "perf_counter", lambda: clock[0])
    log = []

    def side(name, chunks, cost):
        log.append(f"{name} set up")
        clock[0] += 100.0
        yield
        for _ in range(chunks):
            log.append(name)
            clock[0] += cost
            yield True
        log.append(f"{name} done")
        yield False
        log.append(f"{name} closed")
        clock[0] += 1000.0

    walls = bench_env.alternate({"a": side("a", 3, 1.0), "b": side("b", 2, 10.0)})
    assert log == ["a set up", "b set up", "a", "b", "b", "a", "a", "b done", "b closed", "a done", "a closed"]
    assert walls == {"a": 3.0, "b": 20.0}
    # exactly min(n, CHUNKS) chunks, the last ending at the last step
    for n in (1, 7, 10, 25, 1000):
        ends = [k for k in range(n) if bench_env.chunk_ends(k, n)]
        assert len(ends) == min(n, bench_env.CHUNKS) and ends[-1] == n - 1
    assert [k for k in range(25) if bench_env.chunk_ends(k, 25)] == [2, 4, 7, 9, 12, 14, 17, 19, 22, 24]
    assert [k for k in range(1000) if bench_env.chunk_ends(k, 1000)] == list(range(99, 1000, 100))


def test_same_step_autoreset_returns_final_obs():
    envs = PMETPushVectorEnv(num_envs=2, autoreset_mode=AutoresetMode.SAME_STEP, max_episode_steps=2)
    envs.reset(seed=1)
    envs.step(np.zeros((2, 2), np.float32))
    obs, r, term, trunc, info = envs.step(np.zeros((2, 2), np.float32))
    assert np.all(term | trunc)
    assert info["_final_obs"].all() and info["final_obs"][0].shape == (12,)
    assert np.all(info["iteration"] == 2), "the returned observation starts the next iteration"


def test_bad_vector_input_is_a_clear_error():
    envs = PMETPushVectorEnv(num_envs=2)
    with pytest.raises(InvalidArgumentError, match="reset"):
        envs.step(np.zeros((2, 2), np.float32))
    envs.reset(seed=0)
    with pytest.raises(InvalidArgumentError, match="shape"):
        envs.step(np.zeros((3, 2), np.float32))
    with pytest.raises(InvalidArgumentError, match=r"action\[1\]"):
        envs.step(np.array([[0.0, 0.0], [np.nan, 0.0]], np.float32))
    obs, r, *_ = envs.step(np.zeros((2, 2), np.float32))  # still usable
    assert r.shape == (2,)
    with pytest.raises(InvalidArgumentError, match="obs_mode"):
        PMETPushVectorEnv(num_envs=2, obs_mode="goal")


def _same_tree(a, b, path="infos"):
    assert list(a) == list(b), f"{path}: keys {list(a)} vs {list(b)}"
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, dict):
            _same_tree(x, y, f"{path}.{k}")
            continue
        assert type(x) is type(y) and x.dtype == y.dtype and x.shape == y.shape, f"{path}.{k}"
        if x.dtype == object:
            for u, v in zip(x, y):
                if hasattr(u, "control_points"):  # TrialModel: three arrays
                    assert all(
                        np.array_equal(getattr(u, f), getattr(v, f))
                        for f in ("control_points", "push_points", "push_normals")
                    ), f"{path}.{k}"
                else:
                    assert u == v, f"{path}.{k}: {u!r} vs {v!r}"
        else:
            assert np.array_equal(x, y), f"{path}.{k}"


def test_batched_infos_equal_gymnasiums_add_info_env_by_env():
    """The key-at-a-time info merge gives what Gymnasium's _add_info gives one env at a time:
    same keys in the same order, dtypes, values and masks, on a subset of the envs, with new
    trials (their model), autoresets and pushes that were not executed, merged into infos that
    already hold keys."""
    venv = PMETPushVectorEnv(num_envs=5, num_threads=2, scenario="disc")
    seen = []
    batch = venv._batch

    class Spy:
        def __getattr__(self, k):
            return getattr(batch, k)

        def step_into(self, *a):
            r = batch.step_into(*a)
            seen.append(r)
            return r

        def reset_into(self, *a):
            r = batch.reset_into(*a)
            seen.append(r)
            return r

    venv._batch = Spy()
    venv.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(12):
        venv.step(rng.uniform(-1, 1, (5, 2)))
    assert any(t["control_points"] is not None for ts in seen for t in ts)
    for raw in seen:
        idx = [4, 0, 2, 1, 3][: len(raw)]
        infos = [info_from_core(t) for t in raw]
        want = {"extra": np.arange(5.0), "_extra": np.ones(5, dtype=bool)}
        for i, info in zip(idx, infos):
            want = venv._add_info(want, info, i)
        got = venv._merge_infos(
            {"extra": np.arange(5.0), "_extra": np.ones(5, dtype=bool)},
            [info_from_core(t) for t in raw],
            idx,
        )
        _same_tree(got, want)
