"""Prioritized replay: eq. 36-37 sampling (chi-square over 100,000 draws), priority updates,
importance weights, compact storage, shared next states across resets, checkpoint round trip."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch

from pushgrasp.learning.config import ReplayConfig
from pushgrasp.learning.replay import ReplayBuffer, dequantize_height, quantize_height

SHAPE = (16, 16)


def state(k: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(k)
    return (rng.integers(0, 256, (*SHAPE, 3), dtype=np.uint8),
            rng.uniform(0, 0.1, SHAPE).astype(np.float32))


def filled(n: int, **cfg) -> ReplayBuffer:
    buf = ReplayBuffer(ReplayConfig(capacity=cfg.pop("capacity", 100), **cfg), SHAPE)
    for i in range(n):
        c, h = state(i)
        c2, h2 = state(i + 1)
        buf.add(c, h, "push" if i % 2 else "grasp", i % 36, i % 16, (3 * i) % 16, 0.5, c2, h2,
                False)
    return buf


def expected_probabilities(td: np.ndarray, alpha: float) -> np.ndarray:
    """Eq. 36-37 by hand: rank 1 = largest |TD error|, D = 1/rank, P = D^alpha / sum D^alpha."""
    order = sorted(range(len(td)), key=lambda i: -abs(td[i]))
    d = np.empty(len(td))
    for rank, i in enumerate(order, start=1):
        d[i] = (1.0 / rank) ** alpha
    return d / d.sum()


def chi2_critical(df: int, z: float = 3.0902) -> float:
    """Upper 0.1 % point of chi-square (Wilson-Hilferty; z = 3.0902 is the normal 0.999 point)."""
    return df * (1 - 2 / (9 * df) + z * math.sqrt(2 / (9 * df))) ** 3


def chi2(counts: np.ndarray, p: np.ndarray) -> float:
    e = counts.sum() * p
    return float(((counts - e) ** 2 / e).sum())


def test_sampler_matches_eq_36_over_100000_draws():
    n, alpha, draws = 40, 0.7, 100_000
    buf = filled(n, alpha=alpha)
    td = np.random.default_rng(1).permutation(n) * 0.01 + 0.001  # distinct errors
    buf.update_priorities(np.arange(n), td)
    p = expected_probabilities(td, alpha)
    np.testing.assert_allclose(buf.probabilities(), p, rtol=1e-12)
    idx, w = buf.sample(draws, np.random.default_rng(2))
    counts = np.bincount(idx, minlength=n)
    assert chi2(counts, p) < chi2_critical(n - 1)
    assert np.all(w == 1.0)  # beta = 0: no importance weights
    # the statistic can fail: the same draws are far from uniform and from the reversed ranking
    assert chi2(counts, np.full(n, 1 / n)) > 10 * chi2_critical(n - 1)
    assert chi2(counts, expected_probabilities(-td + td.max() + 0.001, alpha)) > \
        10 * chi2_critical(n - 1)


def test_priorities_update_changes_the_ranking():
    buf = filled(5, alpha=1.0)
    buf.update_priorities(np.arange(5), [0.1, 0.2, 0.3, 0.4, 0.5])
    p = buf.probabilities()
    assert np.argmax(p) == 4 and p[4] == pytest.approx(1 / (1 + 1 / 2 + 1 / 3 + 1 / 4 + 1 / 5))
    buf.update_priorities([0], [-9.0])  # |TD error| ranks
    p = buf.probabilities()
    assert np.argmax(p) == 0 and p[4] == pytest.approx(p[0] / 2)
    # a new transition enters at the top priority (max |TD| so far), to be replayed soon
    c, h = state(99)
    i = buf.add(c, h, "grasp", 0, 0, 0, 1.0, c, h, True)
    assert buf.td[i] == 9.0


def test_importance_weights_and_exclusion():
    buf = filled(10, alpha=0.7, beta=0.5)
    buf.update_priorities(np.arange(10), np.arange(10) * 0.1)
    idx, w = buf.sample(2000, np.random.default_rng(0), exclude=[9])
    assert 9 not in idx  # the excluded (largest-error) slot is never drawn
    p = buf.probabilities()
    p[9] = 0
    p /= p.sum()
    expected = (9 * p[idx]) ** -0.5 / (9 * p[p > 0].min()) ** -0.5
    np.testing.assert_allclose(w, expected)
    assert w.max() <= 1.0 and w.min() > 0


def test_heights_are_stored_in_tenths_of_a_millimetre():
    h = np.array([[0.0, 0.01234, 0.30004], [1.0, 7.0, -0.01]], np.float32)
    q = quantize_height(h)
    assert q.dtype == np.uint16
    np.testing.assert_allclose(dequantize_height(q), [[0, 0.0123, 0.3], [1.0, 6.5535, 0]],
                               atol=1e-6)
    assert np.abs(dequantize_height(quantize_height(h[:1])) - h[:1]).max() <= 0.5e-4 + 1e-7


def test_next_states_are_shared_and_survive_resets_and_wraparound():
    buf = ReplayBuffer(ReplayConfig(capacity=4), SHAPE)
    states = [state(k) for k in range(10)]
    # episode A: s0 -> s1 -> s2 (reset after), episode B: s3 -> s4 -> s5 -> s6 (pending)
    chain = [(0, 1), (1, 2), (3, 4), (4, 5), (5, 6)]
    for k, (a, b) in enumerate(chain):
        buf.add(*states[a], "push", k, 1, 2, 0.0, *states[b], done=(b == 2))
    assert len(buf) == 4  # capacity: (0, 1) was dropped
    assert buf.next_written == 1  # only s2 needed its own copy (the scene was reset after it)
    got = buf.get(np.arange(4))
    by_rotation = {int(r): i for i, r in enumerate(got.rotation)}
    for k, (a, b) in enumerate(chain[1:], start=1):
        i = by_rotation[k]
        np.testing.assert_array_equal(got.color[i], states[a][0])
        np.testing.assert_array_equal(got.next_color[i], states[b][0])
        np.testing.assert_allclose(got.next_height[i], states[b][1], atol=0.6e-4)
    assert got.done[by_rotation[1]] and not got.done[by_rotation[2]]


def test_state_dict_round_trips_through_weights_only_load(tmp_path):
    buf = filled(7, capacity=5)
    buf.update_priorities(np.arange(5), np.arange(5) * 0.3)
    c, h = state(50)
    buf.add(c, h, "grasp", 3, 4, 5, 1.0, *state(51), True)  # a reset follows
    f = io.BytesIO()
    torch.save(buf.state_dict(), f)
    f.seek(0)
    loaded = torch.load(f, weights_only=True)
    other = ReplayBuffer(ReplayConfig(capacity=5), SHAPE)
    other.load_state_dict(loaded)
    for name in ("color", "depth", "td", "next_ref", "primitive", "reward", "stamp"):
        np.testing.assert_array_equal(getattr(other, name), getattr(buf, name))
    a, b = buf.get(np.arange(5)), other.get(np.arange(5))
    np.testing.assert_array_equal(a.next_color, b.next_color)
    np.testing.assert_array_equal(buf.probabilities(), other.probabilities())
    with pytest.raises(ValueError, match="replay.capacity"):
        ReplayBuffer(ReplayConfig(capacity=6), SHAPE).load_state_dict(loaded)


def test_memmap_storage_and_its_size(tmp_path):
    cfg = ReplayConfig(capacity=10000, storage="memmap", memmap_dir=str(tmp_path))
    buf = ReplayBuffer(cfg, (224, 224))
    per_state = 224 * 224 * 3 + 224 * 224 * 2
    assert per_state == 250_880  # uint8 colour + uint16 height
    assert buf.color.nbytes + buf.depth.nbytes == 10000 * per_state  # 2.5 GB, on disk
    c = np.full((224, 224, 3), 7, np.uint8)
    h = np.full((224, 224), 0.05, np.float32)
    buf.add(c, h, "grasp", 1, 2, 3, 1.0, c, h, False)
    assert buf.get([0]).color[0, 0, 0, 0] == 7 and buf.get([0]).height[0, 0, 0] == \
        pytest.approx(0.05)
    with pytest.raises(ValueError, match="memmap_dir"):
        ReplayConfig(storage="memmap").validate()


def test_bad_input_is_named():
    buf = filled(2)
    c, h = state(0)
    with pytest.raises(ValueError, match="primitive"):
        buf.add(c, h, "poke", 0, 0, 0, 0.0, c, h, False)
    with pytest.raises(ValueError, match="shape"):
        buf.add(c[:8], h[:8], "push", 0, 0, 0, 0.0, c, h, False)
    with pytest.raises(ValueError, match="replay.alpha"):
        ReplayConfig(alpha=-1).validate()
