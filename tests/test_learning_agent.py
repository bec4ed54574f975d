"""Agent: eq. 40 selection, rewards, eq. 34 labels and eq. 41 loss against hand-computed values,
target-network freezing, gradient only at the executed pixel, a real learning signal, bf16."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from pushgrasp.learning.agent import Agent, huber, reward
from pushgrasp.learning.config import AblationConfig, AgentConfig, ModelConfig
from pushgrasp.learning.selection import Candidates, selection_rules
from pushgrasp.learning.selection.argmax import greedy
from pushgrasp.learning.selection.edge_first import EDGE_FIRST_SKIP_PIXELS, EdgeFirst
from pushgrasp.learning.synthetic import SyntheticWorkcell
from pushgrasp.workcell import Action

SIZE = 64


def tiny(**kw) -> ModelConfig:
    cfg = ModelConfig(name="tiny", trunk="light", trunk_scale=0.5, trunk_stride=4,
                      light_channels=[8, 8, 8], head_channels=8, device="cpu", precision="fp32")
    for k, v in kw.items():
        setattr(cfg, k, v)
    return cfg


def make_agent(agent: AgentConfig | None = None, ablation: AblationConfig | None = None,
               **model) -> Agent:
    return Agent(tiny(**model), agent or AgentConfig(), ablation, heightmap_size=SIZE, seed=0)


def constant(net, push: float, grasp: float) -> None:
    """Make every Q value of ``net`` equal ``push`` / ``grasp`` (last conv: weight 0, bias b)."""
    with torch.no_grad():
        for sub, b in ((net.push, push), (net.grasp, grasp)):
            sub.head[-1].weight.zero_()
            sub.head[-1].bias.fill_(b)


def scene(seed: int = 0):
    return SyntheticWorkcell(size=SIZE, n_objects=3, seed=seed, block_half=4).observe()


def test_rewards_follow_eqs_42_to_45_and_the_ablation():
    cfg, full, nopush = AgentConfig(), AblationConfig(), AblationConfig(no_push_reward=True)
    assert reward("grasp", True, True, True, cfg, full) == 1.0
    assert reward("grasp", True, False, True, cfg, full) == 0.0
    assert reward("push", True, False, True, cfg, full) == 0.5
    assert reward("push", True, False, False, cfg, full) == 0.0
    assert reward("push", True, False, True, cfg, nopush) == 0.0
    assert reward("grasp", True, True, True, cfg, nopush) == 1.0
    assert reward("push", False, False, True, cfg, full) == 0.0  # not executed


def test_epsilon_decays_exponentially_from_half_to_a_tenth():
    a = make_agent()
    assert a.epsilon(0) == 0.5
    assert a.epsilon(1) == pytest.approx(0.5 * 0.99946)
    assert a.epsilon(3000) == pytest.approx(0.1, abs=2e-3)
    assert a.epsilon(10**6) == 0.1
    vpg = make_agent(AgentConfig(epsilon_decay=0.9998))
    assert vpg.epsilon(1000) == pytest.approx(max(0.5 * 0.9998 ** 1000, 0.1))


def test_selection_is_the_argmax_over_both_maps_eq_40():
    a = make_agent()
    push, grasp = torch.zeros(36, SIZE, SIZE), torch.zeros(36, SIZE, SIZE)
    push[3, 10, 20], grasp[30, 5, 6] = 0.7, 0.9
    act = a.argmax({"push": push, "grasp": grasp}, np.zeros((SIZE, SIZE), np.float32))
    assert (act.primitive, act.rotation, act.row, act.col) == ("grasp", 30, 5, 6)
    assert act.q_value == pytest.approx(0.9) and act.num_rotations == 36
    push[7, 1, 2] = 1.5
    assert greedy({"push": push, "grasp": grasp}).primitive == "push"
    # grasp-only: the push map is neither computed nor consulted
    go = make_agent(ablation=AblationConfig(grasp_only=True))
    constant(go.online, push=5.0, grasp=0.25)
    hm = scene()
    sel = go.select(hm.color, hm.height, 0, np.random.default_rng(0), explore=False)
    assert set(sel.maps) == {"grasp"} and sel.action.primitive == "grasp"
    assert sel.action.q_value == pytest.approx(0.25)


def test_exploration_picks_random_primitives_at_epsilon_one():
    hm = scene()
    rng = np.random.default_rng(0)
    a = make_agent(AgentConfig(epsilon_start=1.0, epsilon_end=1.0))
    picks = [a.select(hm.color, hm.height, 0, rng) for _ in range(20)]
    assert all(p.explored for p in picks)
    assert {p.action.primitive for p in picks} == {"push", "grasp"}
    u = make_agent(AgentConfig(epsilon_start=1.0, epsilon_end=1.0, exploration="uniform"))
    pixels = {(p.action.row, p.action.col) for p in
              (u.select(hm.color, hm.height, 0, rng) for _ in range(10))}
    assert len(pixels) > 5


def test_labels_and_losses_equal_hand_computed_values():
    a = make_agent()
    constant(a.target, push=0.2, grasp=0.8)
    constant(a.online, push=0.3, grasp=0.3)
    hm = scene()
    # eq. 34: y = r + gamma * max over both target maps = 0.5 + 0.5 * 0.8
    nv = a.next_values(hm.color, hm.height)
    assert nv[0] == pytest.approx(0.8, abs=1e-6)
    assert a.labels([0.5, 0.5, 1.0], [0.8, 0.8, 0.8], [False, True, False]) == pytest.approx(
        [0.9, 0.5, 1.4])
    constant(a.target, push=2.0, grasp=0.8)  # the future term takes the larger primitive
    assert a.next_values(hm.color, hm.height)[0] == pytest.approx(2.0, abs=1e-6)
    go = make_agent(ablation=AblationConfig(grasp_only=True))
    constant(go.target, push=2.0, grasp=0.8)
    assert go.next_values(hm.color, hm.height)[0] == pytest.approx(0.8, abs=1e-6)
    # eq. 41 on the online Q = 0.3: grasp y = 0.9 -> 0.5 * 0.6^2 = 0.18, twice (theta and
    # theta + 180 deg); push y = 3.0 -> |e| - 0.5 = 2.2. Weights (1, 0.5): mean(0.36, 1.1).
    colors, heights = np.stack([hm.color, hm.color]), np.stack([hm.height, hm.height])
    res = a.learn(colors, heights, [1, 0], [4, 30], [10, 20], [11, 40], [0.9, 3.0], [1.0, 0.5])
    assert res.loss == pytest.approx((0.36 + 0.5 * 2.2) / 2, rel=1e-5)
    assert res.td_errors == pytest.approx([0.6, 2.7], rel=1e-5)
    assert res.q_values == pytest.approx([0.3, 0.3], rel=1e-5)
    single = make_agent(AgentConfig(grasp_symmetric_loss=False))
    constant(single.online, push=0.3, grasp=0.3)
    res = single.learn(hm.color, hm.height, [1], [4], [10], [11], [0.9])
    assert res.loss == pytest.approx(0.18, rel=1e-5)
    e = torch.tensor([-3.0, -1.0, -0.5, 0.0, 0.99, 2.0])
    assert huber(e).tolist() == pytest.approx([2.5, 0.5, 0.125, 0.0, 0.5 * 0.99 ** 2, 1.5])


def test_no_change_future_zero_drops_the_future_term_of_failures_that_changed_nothing():
    """VPG's label rule (agent.no_change_future=zero) against eq. 34 (bootstrap, the paper)."""
    paper, vpg = make_agent(), make_agent(AgentConfig(no_change_future="zero"))
    # (done, change detected, grasp success) -> no future term?
    cases = [(False, False, False), (False, True, False), (False, True, True), (True, True, True)]
    assert [paper.no_future(*c) for c in cases] == [False, False, False, True]
    assert [vpg.no_future(*c) for c in cases] == [True, False, False, True]
    keep = make_agent(AgentConfig(bootstrap_on_reset=True, no_change_future="zero"))
    assert [keep.no_future(*c) for c in cases] == [True, False, False, False]  # reset bootstraps
    constant(vpg.target, push=0.2, grasp=0.8)
    hm = scene()
    nv, _, _ = vpg.bootstrap(hm.color, hm.height, vpg.no_future(False, False, False))
    assert vpg.labels([0.0], [nv], [True]) == pytest.approx([0.0])  # not 0.5 * 0.8
    nv, _, _ = vpg.bootstrap(hm.color, hm.height, vpg.no_future(False, True, False))
    assert vpg.labels([0.0], [nv], [False]) == pytest.approx([0.4], abs=1e-6)
    with pytest.raises(ValueError, match="no_change_future"):
        AgentConfig(no_change_future="never").validate()


def test_target_network_is_frozen_between_syncs():
    a = make_agent(AgentConfig(target_sync_every=3, learning_rate=0.01))
    hm = scene()
    frozen = {k: v.clone() for k, v in a.target.state_dict().items()}

    def same(sd1, sd2) -> bool:
        return all(torch.equal(sd1[k], sd2[k]) for k in sd1)

    for step in range(1, 4):
        a.learn(hm.color, hm.height, [step % 2], [step], [30], [30], [1.0])
        if step < 3:
            assert same(a.target.state_dict(), frozen), f"target moved at update {step}"
            assert not same(a.online.state_dict(), frozen)
            assert a.target_version == 0
    assert a.target_version == 1 and same(a.target.state_dict(), a.online.state_dict())
    assert all(not p.requires_grad for p in a.target.parameters())


def test_step_schedule_scales_the_learning_rate_from_the_listed_step_on():
    """lr_decay_at=[2]: steps 0 and 1 at lr, step 2 on at lr * factor. Oracle: a twin at a
    constant rate (plain SGD, no decay) makes the same first two steps and a 10x larger third."""
    cfg = AgentConfig(learning_rate=0.01, lr_decay_at=[2], lr_decay_factor=0.1, momentum=0.0,
                      weight_decay=0.0)
    assert [cfg.learning_rate_at(u) for u in (0, 1, 2, 99)] == pytest.approx(
        [0.01, 0.01, 0.001, 0.001])
    assert AgentConfig(lr_decay_at=[10, 20]).learning_rate_at(20) == pytest.approx(1e-6)
    def moved(agent, before) -> float:
        return sum(float((p.detach() - b).abs().sum())
                   for p, b in zip(agent.online.parameters(), before, strict=True))

    decayed = make_agent(cfg)
    const = make_agent(AgentConfig(learning_rate=0.01, momentum=0.0, weight_decay=0.0))
    hm = scene()
    for step in range(3):
        before = [p.detach().clone() for p in decayed.online.parameters()]
        for a in (decayed, const):
            a.learn(hm.color, hm.height, [1], [3], [30], [30], [1.0])
        d_dec = moved(decayed, before)
        d_const = moved(const, before)
        assert d_dec > 0
        assert d_dec == pytest.approx(d_const if step < 2 else 0.1 * d_const, rel=1e-4)
    with pytest.raises(ValueError, match="lr_decay_at"):
        AgentConfig(lr_decay_at=[0]).validate()
    with pytest.raises(ValueError, match="lr_decay_factor"):
        AgentConfig(lr_decay_factor=0.0).validate()


def test_only_the_executed_pixel_and_rotation_receive_gradient():
    a = make_agent()
    hm = scene()
    x = a.inputs(hm.color, hm.height)
    r, row, col, y = 5, 20, 33, 0.7
    maps = a.online.grasp(x)  # all 36 rotations, full resolution
    maps.retain_grad()
    loss = huber(maps[r, row, col] - y) + huber(maps[(r + 18) % 36, row, col] - y)
    loss.backward()
    nz = maps.grad.nonzero().tolist()
    assert sorted(nz) == sorted([[r, row, col], [r + 18, row, col]])
    ref = {n: p.grad.clone() for n, p in a.online.grasp.named_parameters()}
    # the training path (trunks at the executed rotations only) gives the same gradient
    a.online.zero_grad()
    per, _ = a.loss_terms(hm.color, hm.height, [1], [r], [row], [col], [y])
    per.sum().backward()
    for n, p in a.online.grasp.named_parameters():
        torch.testing.assert_close(p.grad, ref[n], rtol=1e-4, atol=1e-6)
    assert all(p.grad is None or not p.grad.any() for p in a.online.push.parameters())


def fixed_transitions():
    """Grasps on block centres (reward 1) and on empty table (reward 0), episode ends (y = r)."""
    out = []
    for seed in range(3):
        cell = SyntheticWorkcell(size=SIZE, n_objects=2, seed=seed, block_half=4)
        hm = cell.observe()
        b = cell.blocks[0]
        empty = np.argwhere(hm.height == 0)[seed * 97]
        out.append((hm, int(b.row), int(b.col), 1.0))
        out.append((hm, int(empty[0]), int(empty[1]), 0.0))
    return out


def test_updates_drive_q_at_rewarded_pixels_towards_the_labels():
    a = make_agent(AgentConfig(learning_rate=0.02, weight_decay=0.0))
    data = fixed_transitions()
    colors = np.stack([d[0].color for d in data])
    heights = np.stack([d[0].height for d in data])
    prim, rot = [1] * len(data), [(7 * i) % 36 for i in range(len(data))]
    rows, cols = [d[1] for d in data], [d[2] for d in data]
    labels = np.array([d[3] for d in data])
    before = a.learn(colors, heights, prim, rot, rows, cols, labels).td_errors
    for _ in range(250):
        after = a.learn(colors, heights, prim, rot, rows, cols, labels)
    assert before.mean() > 0.3  # the untrained net is far from the labels
    assert after.td_errors.max() < 0.15 and after.td_errors.mean() < 0.25 * before.mean()
    q = after.q_values
    assert q[labels == 1].min() > q[labels == 0].max()  # rewarded pixels now rank first

    # bf16 autocast agrees with fp32 on these fixed inputs: maps within bf16 rounding of each
    # other, and the bf16 choice is, under fp32, as good as the fp32 choice up to that rounding
    bf = Agent(tiny(precision="bf16"), AgentConfig(), heightmap_size=SIZE)
    bf.load_state_dict(a.state_dict())
    assert bf.amp_dtype == torch.bfloat16 and a.amp_dtype is None
    for hm in (data[0][0], data[2][0]):
        m32 = a.q_maps(hm.color, hm.height)
        m16 = bf.q_maps(hm.color, hm.height)
        err = max(float((m32[p] - m16[p]).abs().max()) for p in m32)
        mean_err = max(float((m32[p] - m16[p]).abs().mean()) for p in m32)
        spread = max(float(m.max() - m.min()) for m in m32.values())
        assert 0 < mean_err < 0.01 * spread and err < 0.15 * spread  # bf16: 8-bit mantissa
        c32, c16 = greedy(m32), greedy(m16)
        assert c16.primitive == c32.primitive
        assert float(m32[c16.primitive][c16.rotation, c16.row, c16.col]) >= c32.q_value - 2 * err


def test_object_mask_keeps_actions_near_objects_and_off_bare_table():
    """action_mask=objects: the argmax of selection and of the labels' future term only looks
    at pixels within grasp/push_mask_pixels of something on the table (hand-placed block)."""
    height = np.zeros((SIZE, SIZE), np.float32)
    height[30:36, 40:46] = 0.05  # one block, rows 30-35, cols 40-45
    color = np.zeros((SIZE, SIZE, 3), np.uint8)
    push, grasp = torch.zeros(36, SIZE, SIZE), torch.zeros(36, SIZE, SIZE)
    grasp[4, 5, 5] = 3.0  # bare table far from the block: the unmasked favourite
    grasp[9, 33, 49] = 1.0  # 4 pixels right of the block: allowed for grasps (<= 5)
    push[2, 33, 60] = 2.0  # 15 pixels right: allowed for pushes (<= 25), not for grasps
    plain = make_agent()
    assert plain.argmax({"push": push, "grasp": grasp}, height).row == 5
    a = make_agent(AgentConfig(action_mask="objects"))
    masks = a.candidates({"push": push, "grasp": grasp}, height).masks
    assert bool(masks["grasp"][33, 50]) and not bool(masks["grasp"][33, 51])
    assert bool(masks["push"][60, 43]) and not bool(masks["push"][61, 43])
    act = a.argmax({"push": push, "grasp": grasp}, height)
    assert (act.primitive, act.row, act.col, act.q_value) == ("push", 33, 60, 2.0)
    act = a.argmax({"grasp": grasp}, height)
    assert (act.rotation, act.row, act.col) == (9, 33, 49)
    # an empty table: nothing to avoid
    assert a.candidates({"grasp": grasp}, np.zeros_like(height)).masks is None
    # the future term of eq. 34 takes its max over the same allowed pixels
    with torch.no_grad():
        for net in (a.target.push, a.target.grasp):
            net.head[-1].weight.zero_()
            net.head[-1].bias.fill_(0.0)
    maps = a.q_maps(color, height, network="target")
    assert a.next_values(color, height)[0] == pytest.approx(
        max(float(m[:, masks[p]].max()) for p, m in maps.items()))


def test_landing_check_moves_the_greedy_grasp_to_the_best_accepted_candidate():
    """primitives.grasp_landing=clear: the grasp is the highest-Q candidate the workcell's
    landing check accepts; the best grasp if it accepts none; a better push still wins."""
    g = torch.zeros(36, SIZE, SIZE)
    g[3, 10, 10], g[5, 20, 30], g[7, 40, 40] = 0.9, 0.8, 0.7
    maps = {"push": torch.full((36, SIZE, SIZE), 0.1), "grasp": g}
    assert (greedy(maps).rotation, greedy(maps).row) == (3, 10)
    asked = []

    def landing(r, row, col):
        asked.append((r, row, col))
        return (r, row, col) == (7, 40, 40)

    best = greedy(maps, accept=landing)
    assert (best.primitive, best.rotation, best.row, best.col) == ("grasp", 7, 40, 40)
    assert best.q_value == pytest.approx(0.7)
    assert asked[:3] == [(3, 10, 10), (5, 20, 30), (7, 40, 40)]
    none = greedy(maps, accept=lambda *c: False)
    assert (none.rotation, none.row, none.col) == (3, 10, 10)  # nothing clear: the best grasp
    maps["push"][0, 1, 1] = 0.75
    assert greedy(maps, accept=landing).primitive == "push"  # 0.75 beats the clear 0.7


def test_labels_future_term_takes_its_max_over_the_grasps_the_landing_check_accepts():
    """With a landing check set, eq. 34's max (target_max) and double DQN's argmax range over
    the grasps selection may take: here, those more than 4 columns from the unrestricted
    best (grasps only)."""
    for future in ("target_max", "double"):
        a = make_agent(AgentConfig(future_value=future), AblationConfig(grasp_only=True))
        hm = scene()
        net = "target" if future == "target_max" else "online"
        m = a.q_maps(hm.color, hm.height, network=net)["grasp"]
        col0 = int(m.max(dim=1).values.max(dim=0).values.argmax())
        far = (torch.arange(SIZE) - col0).abs() > 4
        cell = SimpleNamespace(landing_check=lambda height, k, far=far: (
            lambda r, i, j: bool(far[j])))
        a.set_rules(selection_rules(a.cfg, 36, cell))
        best_allowed = float(m[:, :, far].max())
        assert best_allowed < float(m.max())
        value, best, _ = a.bootstrap(hm.color, hm.height, False)
        if future == "target_max":
            assert value == pytest.approx(best_allowed, abs=1e-6)
        else:
            r, row, col = (int(v) for v in best[1:])
            assert bool(far[col]) and float(m[r, row, col]) == pytest.approx(best_allowed,
                                                                            abs=1e-6)
            target = a.q_maps(hm.color, hm.height, network="target")["grasp"]
            assert value == pytest.approx(float(target[r, row, col]), abs=1e-6)
            # the argmax as an Action: what the next greedy selection on these maps takes
            maps = a.q_maps(hm.color, hm.height)
            again = a.action_at(best, maps)
            assert again == a.select(hm.color, hm.height, 0, np.random.default_rng(0),
                                     explore=False, maps=maps).action
            assert a.select(hm.color, hm.height, 0, np.random.default_rng(0), explore=False,
                            maps=maps, greedy=again).action is again
            with pytest.raises(ValueError, match="pass maps="):
                a.select(hm.color, hm.height, 0, np.random.default_rng(0), greedy=again)


def test_edge_first_takes_a_grasp_on_a_border_object_within_the_bonus_and_keeps_the_labels():
    """agent.edge_first_pixels: the best grasp centred on an object pixel within that many
    pixels of the heightmap's border replaces the greedy action when its Q is at most
    edge_first_bonus below it; bare table at the border is never a candidate; masks and the
    landing check still apply; the labels' future term is still eq. 34's greedy value."""
    height = np.zeros((SIZE, SIZE), np.float32)
    for r, c in ((30, 30), (2, 40), (40, SIZE - 4)):
        height[r - 1:r + 2, c - 1:c + 2] = 0.03  # three small objects
    g = torch.full((36, SIZE, SIZE), -1.0)
    g[:, 0, :] = 5.0  # bare table along the top border: never an edge-first candidate
    g[3, 30, 30] = 1.0  # the greedy grasp on an object, mid-table
    g[5, 2, 40] = 0.8  # on an object 2 pixels from the top border
    g[6, 40, SIZE - 4] = 0.7  # on an object 3 pixels from the right border
    g[:, 0, 0] = -1.0
    maps = {"push": torch.full((36, SIZE, SIZE), 0.1), "grasp": g}
    on_objects = {p: torch.from_numpy(height > 0.01) for p in ("push", "grasp")}
    plain = make_agent()
    assert (greedy(maps, on_objects).row, greedy(maps, on_objects).col) == (30, 30)

    def chosen(pixels, bonus=float("inf"), masks=on_objects, landing=None):
        rule = EdgeFirst(pixels, bonus, AgentConfig().mask_height)
        act = rule.override(greedy(maps, masks, landing),
                            Candidates(maps, height, 0, masks, landing))
        return act.primitive, act.rotation, act.row, act.col, round(act.q_value, 6)

    assert chosen(3) == ("grasp", 5, 2, 40, 0.8)  # its own, unraised Q
    assert chosen(3, bonus=0.25) == ("grasp", 5, 2, 40, 0.8)
    assert chosen(3, bonus=0.1) == ("grasp", 3, 30, 30, 1.0)  # 0.8 + 0.1 < 1.0
    assert chosen(2)[2:] == (1, 39, -1.0)  # row 2 lies outside a 2-pixel band; row 1 is in
    assert chosen(1)[2:4] == (30, 30)  # no object pixel within 1 of the border: the greedy one
    assert chosen(4, masks=None)[2:4] == (2, 40)  # not the bare table's 5.0
    no_top = {p: m.clone() for p, m in on_objects.items()}
    no_top["grasp"][:5] = False
    assert chosen(4, masks=no_top)[2:4] == (40, SIZE - 4)
    assert chosen(4, landing=lambda r, i, j: (i, j) != (2, 40) and i > 1)[2:4] == (40, SIZE - 4)
    assert chosen(4, landing=lambda r, i, j: i == 30)[2:4] == (30, 30)  # none accepted
    # through select: on only when the option is set, and the labels keep the greedy value
    color = np.zeros((SIZE, SIZE, 3), np.uint8)
    on = make_agent(AgentConfig(edge_first_pixels=3, edge_first_bonus=10.0))  # 0.8 + 10 > 5
    constant(on.target, 0.1, 0.2)
    rng = np.random.default_rng(0)
    assert on.select(color, height, 0, rng, explore=False, maps=maps).action.row == 2
    off = plain.select(color, height, 0, rng, explore=False, maps=maps).action
    assert (off.row, off.q_value) == (0, 5.0)  # unmasked greedy: the bare-table 5.0
    assert on.next_values(color, height)[0] == pytest.approx(0.2)


def test_a_view_margin_keeps_every_action_inside_the_workspace_with_the_same_weights():
    """Agent.set_view (workcell.view_margin_pixels): the networks take the larger heightmap with
    unchanged weights; the greedy action, its labels' future term, uniform exploration and
    edge_first never act in the margin, and edge_first's band is counted from the workspace's
    border, not the heightmap's."""
    m, big = 8, SIZE + 2 * 8
    a = make_agent(AgentConfig(edge_first_pixels=3, edge_first_bonus=float("inf")))
    weights = {k: v.clone() for k, v in a.online.state_dict().items()}
    a.set_view(big, m)
    assert a.size == big and a.view_margin == m
    assert all(torch.equal(weights[k], v) for k, v in a.online.state_dict().items())
    color, height = np.zeros((big, big, 3), np.uint8), np.zeros((big, big), np.float32)
    assert a.q_maps(color, height)["grasp"].shape == (36, big, big)
    for r, c in ((3, 40), (m + 2, 40), (40, 40)):  # in the margin, at the border, mid-table
        height[r - 1:r + 2, c - 1:c + 2] = 0.03
    g = torch.full((36, big, big), -1.0)
    g[:, :m] = 9.0  # the margin has the best Q everywhere: never chosen
    g[:, :, -m:] = 9.0
    g[3, 40, 40], g[5, m + 2, 40] = 1.0, 0.8
    maps = {"push": torch.full((36, big, big), 0.1), "grasp": g}
    for mask in ("none", "objects"):
        a.set_rules(selection_rules(dataclasses.replace(a.cfg, action_mask=mask), 36))
        c = a.candidates(maps, height)
        best = a.argmax(maps, height)
        assert (best.row, best.col, best.q_value) == (40, 40, 1.0)
        edge = EdgeFirst(3, float("inf"), a.cfg.mask_height).override(best, c)
        assert (edge.row, edge.col) == (m + 2, 40)  # 2 px inside the workspace's border
    # the object's pixels (rows m + 1 to m + 3) lie outside a 1-pixel band
    assert EdgeFirst(1, float("inf"), a.cfg.mask_height).override(best, c) is best
    constant(a.target, 0.1, 9.0)  # uniform target maps: the future term from inside is 9 too,
    assert a.next_values(color, height)[0] == pytest.approx(9.0)  # and nothing is refused
    u = make_agent(AgentConfig(epsilon_start=1.0, epsilon_end=1.0, exploration="uniform"))
    u.set_view(big, m)
    rng = np.random.default_rng(0)
    picks = [u.select(color, height, 0, rng, maps=maps).action for _ in range(200)]
    assert all(m <= p.row < big - m and m <= p.col < big - m for p in picks)
    assert min(p.row for p in picks) < m + 4 and max(p.col for p in picks) > big - m - 5
    for size, margin in ((big, -1), (big, 2.5), (big, big // 2), (big + 2, m)):
        with pytest.raises(ValueError, match="margin|divisible"):
            make_agent().set_view(size, margin)


@pytest.mark.parametrize("field,value", [("edge_first_pixels", -1), ("edge_first_pixels", 2.5),
                                         ("edge_first_bonus", -0.1),
                                         ("edge_first_bonus", float("nan"))])
def test_edge_first_refuses_bad_settings_by_name(field, value):
    with pytest.raises(ValueError, match=f"agent.{field}"):
        AgentConfig(**{field: value}).validate()


def test_edge_first_stays_away_from_its_last_failed_grasp_until_a_grasp_succeeds():
    """note_outcome: a failed grasp that edge_first chose over the greedy one makes the rule
    skip grasps within EDGE_FIRST_SKIP_PIXELS of it (the greedy grasp is taken instead, or an
    edge grasp elsewhere); a successful grasp ends that; greedy failures change nothing."""
    height = np.zeros((SIZE, SIZE), np.float32)
    for r, c in ((30, 30), (2, 40), (2, 40 + EDGE_FIRST_SKIP_PIXELS + 2)):
        height[r - 1:r + 2, c - 1:c + 2] = 0.03
    g = torch.full((36, SIZE, SIZE), -1.0)
    g[3, 30, 30], g[5, 2, 40], g[7, 2, 40 + EDGE_FIRST_SKIP_PIXELS + 2] = 1.0, 0.9, 0.8
    maps = {"push": torch.full((36, SIZE, SIZE), -2.0), "grasp": g}
    color = np.zeros((SIZE, SIZE, 3), np.uint8)
    rng = np.random.default_rng(0)
    a = make_agent(AgentConfig(action_mask="objects", edge_first_pixels=3))
    edge = a.rules[-1]
    assert isinstance(edge, EdgeFirst)

    def pick():
        return a.select(color, height, 0, rng, explore=False, maps=maps).action

    first = pick()
    assert (first.row, first.col) == (2, 40)
    a.note_outcome(first, grasp_success=False)
    assert edge.skip == [(2, 40)]
    again = pick()  # the other edge object lies outside the skipped square
    assert (again.row, again.col) == (2, 40 + EDGE_FIRST_SKIP_PIXELS + 2)
    a.note_outcome(again, grasp_success=False)
    assert (pick().row, pick().col) == (30, 30)  # both edge spots failed: the greedy grasp
    greedy = pick()
    a.note_outcome(greedy, grasp_success=False)  # a greedy failure leaves the memory alone
    assert edge.skip == [(2, 40), (2, 40 + EDGE_FIRST_SKIP_PIXELS + 2)]
    a.note_outcome(greedy, grasp_success=True)
    assert edge.skip == [] and (pick().row, pick().col) == (2, 40)


def test_no_change_skip_does_not_repeat_a_failed_action_until_the_scene_changes():
    """no_change_skip_pixels: an action that failed and changed nothing is not chosen again, nor
    one of the same primitive within that many pixels and one rotation step of it (a grasp: also
    the same jaw line 180 degrees apart), until a change is detected; an action further away is
    chosen; a change, or forget_outcomes (a new scene), ends the memory; off, it repeats."""
    s = 2
    g = torch.full((36, SIZE, SIZE), -1.0)
    g[4, 30, 30] = 1.0  # the greedy grasp
    g[3, 31, 29] = g[5, 28, 32] = g[22, 30, 30] = g[23, 32, 30] = 0.95  # inside the skipped set
    g[6, 30, 30] = 0.7  # two rotation steps away: allowed
    g[4, 30, 30 + s + 1] = 0.6  # one pixel past the skipped square: allowed
    push = torch.full((36, SIZE, SIZE), -2.0)
    push[4, 30, 30] = 0.5  # another primitive at the same spot is not skipped
    maps = {"push": push, "grasp": g}
    color, height = np.zeros((SIZE, SIZE, 3), np.uint8), np.zeros((SIZE, SIZE), np.float32)
    rng = np.random.default_rng(0)
    a = make_agent(AgentConfig(no_change_skip_pixels=s))
    (rule,) = a.rules

    def pick():
        x = a.select(color, height, 0, rng, explore=False, maps=maps).action
        return x.primitive, x.rotation, x.row, x.col

    assert pick() == ("grasp", 4, 30, 30)
    a.note_outcome(Action("grasp", 4, 30, 30, 1.0), False, changed=False)
    assert rule.failed == [("grasp", 4, 30, 30)]
    assert pick() == ("grasp", 6, 30, 30)
    a.note_outcome(Action("grasp", 6, 30, 30, 0.7), False, changed=False)
    assert pick() == ("grasp", 4, 30, 30 + s + 1)
    a.note_outcome(Action("grasp", 4, 30, 33, 0.6), False, changed=False)
    assert pick() == ("push", 4, 30, 30)
    a.note_outcome(Action("push", 4, 30, 30, 0.5), False, changed=None)  # not known: kept
    assert len(rule.failed) == 3
    # the bootstrap's argmax (greedy=) is searched again when it is a skipped action
    sel = a.select(color, height, 0, rng, explore=False, maps=maps,
                   greedy=Action("grasp", 4, 30, 30, 1.0))
    assert (sel.action.primitive, sel.action.row) == ("push", 30)
    a.note_outcome(Action("push", 4, 30, 30, 0.5), False, changed=True)
    assert rule.failed == [] and pick() == ("grasp", 4, 30, 30)
    a.note_outcome(Action("grasp", 4, 30, 30, 1.0), False, changed=False)
    a.forget_outcomes()
    assert pick() == ("grasp", 4, 30, 30)
    # everything skipped: the plain greedy action rather than none
    rule.failed = [(p, r, 2, 2) for p in ("push", "grasp") for r in range(36)]
    small = torch.zeros(36, 5, 5)
    c = Candidates({"push": small, "grasp": small}, np.zeros((5, 5), np.float32))
    assert rule.restrict(c) is c
    off = make_agent()
    assert off.rules == []  # off: the paper's argmax alone, which repeats
    off.note_outcome(Action("grasp", 4, 30, 30, 1.0), False, changed=False)
    assert off.select(color, height, 0, rng, explore=False, maps=maps).action.row == 30


def test_no_change_skip_works_with_object_masks_and_edge_first():
    """With action_mask=objects the skipped set is taken out of the object masks, and edge_first
    does not bring a skipped edge grasp back."""
    height = np.zeros((SIZE, SIZE), np.float32)
    for r, c in ((30, 30), (2, 40)):
        height[r - 1:r + 2, c - 1:c + 2] = 0.03
    g = torch.full((36, SIZE, SIZE), 5.0)  # bare table: masked out
    g[:, 20:41, 20:41] = -1.0
    g[:, 0:10, 33:48] = -1.0
    g[3, 30, 30], g[5, 2, 40], g[9, 30, 30] = 1.0, 0.9, 0.2
    maps = {"push": torch.full((36, SIZE, SIZE), -2.0), "grasp": g}
    color, rng = np.zeros((SIZE, SIZE, 3), np.uint8), np.random.default_rng(0)
    a = make_agent(AgentConfig(action_mask="objects", edge_first_pixels=3,
                               no_change_skip_pixels=2))

    def pick():
        x = a.select(color, height, 0, rng, explore=False, maps=maps).action
        return x.rotation, x.row, x.col

    assert pick() == (5, 2, 40)  # edge_first's grasp
    a.note_outcome(Action("grasp", 5, 2, 40, 0.9), False, changed=False)
    assert pick() == (3, 30, 30)  # not the skipped edge grasp, not the bare table
    a.note_outcome(Action("grasp", 3, 30, 30, 1.0), False, changed=False)
    assert pick() == (9, 30, 30)


@pytest.mark.parametrize("value", [-1, 2.5, True])
def test_no_change_skip_refuses_bad_settings_by_name(value):
    with pytest.raises(ValueError, match="agent.no_change_skip_pixels"):
        AgentConfig(no_change_skip_pixels=value).validate()


@pytest.mark.parametrize("r", [0, 1, 5, 25])
def test_dilate_equals_one_square_window(r):
    """The action masks' separable dilation gives what one (2r + 1)^2 max window gives (the
    oracle), on random occupancy with objects at the borders."""
    from pushgrasp.learning.selection.object_mask import dilate

    g = torch.Generator().manual_seed(r)
    occ = (torch.rand(1, 1, 70, 61, generator=g) > 0.97).float()
    occ[0, 0, 0, 0] = occ[0, 0, -1, 30] = 1.0
    oracle = torch.nn.functional.max_pool2d(occ, 2 * r + 1, stride=1, padding=r)
    assert torch.equal(dilate(occ, r), oracle)
