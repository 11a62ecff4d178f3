"""DESCENT network: shapes on batched heterographs, batching consistency, invariances, DDP-safety, overfitting."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from torch_geometric.data import Batch
from torch_geometric.loader import DataLoader

from descent_pyg.core.config import LossConfig, ModelConfig
from descent_pyg.core.errors import DescentInputError
from descent_pyg.core.keys import AGENT, AGENT_TO_AGENT
from descent_pyg.losses import compute_losses
from descent_pyg.model import SCENE_ENCODERS, Descent, focal_index
from scene_fixtures import move_scene, permute_scene, random_scene

FUT, POINTS = 50, 20
# The synthetic scenes hold no candidate routes: these tests run the paper's learned-query decoder (the route
# decoder is tested on real map data in test_model_route_decoder.py).
PAPER = ModelConfig(decoder="query")
SMALL = dataclasses.replace(PAPER, hidden_dim=32, num_heads=4, motion_layers=1, scene_layers=2, decoder_depth=1, dropout=0.0)


def _scenes():
    return [
        random_scene(6, 40, seed=0),
        random_scene(1, 12, seed=1),
        random_scene(4, 25, seed=2, isolate_focal=True),
        random_scene(9, 60, seed=3),
    ]


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Tiny ops on a loaded 2-core machine run ~20x slower with OpenMP thread contention."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def scenes():
    return _scenes()


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    return Descent(PAPER, hist_dim=6, fut_len=FUT, num_points=POINTS).eval()


def test_parameter_count_matches_paper_scale(model):
    assert 3.0e6 < model.num_parameters() < 3.4e6


def test_fixture_isolated_focal_has_no_agent_edges(scenes):
    ei = scenes[2][AGENT_TO_AGENT].edge_index
    assert ei.shape[1] > 0 and not bool((ei == 0).any())
    assert scenes[1][AGENT_TO_AGENT].edge_index.shape == (2, 0)


@pytest.mark.parametrize("name", sorted(SCENE_ENCODERS))
def test_forward_shapes_batched(scenes, name):
    torch.manual_seed(0)
    cfg = dataclasses.replace(PAPER, scene_encoder=name)
    net = Descent(cfg, hist_dim=6, fut_len=FUT, num_points=POINTS).eval()
    batch = next(iter(DataLoader(scenes, batch_size=len(scenes))))
    with torch.no_grad():
        out = net(batch)
    b, k = len(scenes), cfg.num_modes
    assert out["loc"].shape == (b, k, FUT, 3) and out["var"].shape == (b, k, FUT, 3)
    assert out["logits"].shape == (b, k)
    assert all(bool(torch.isfinite(out[key]).all()) for key in ("loc", "var", "logits"))
    assert bool((out["var"] > 0).all())
    assert torch.equal(out["focal_pos"], batch[AGENT].pos[batch[AGENT].focal])


def test_batched_equals_single_scene(model, scenes):
    with torch.no_grad():
        batched = model(Batch.from_data_list(scenes))
        for i, scene in enumerate(scenes):
            single = model(scene)
            torch.testing.assert_close(batched["loc"][i], single["loc"][0], atol=1e-4, rtol=1e-4)
            torch.testing.assert_close(batched["logits"][i], single["logits"][0], atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("name,a2s", [(n, False) for n in sorted(SCENE_ENCODERS)] + [("transformer_conv", True)])
def test_rigid_motion_and_permutation_invariance(scenes, name, a2s):
    torch.manual_seed(0)
    net = Descent(dataclasses.replace(PAPER, scene_encoder=name, agent_to_segment=a2s), 6, FUT, POINTS).eval()
    base = Batch.from_data_list(scenes)
    moved = Batch.from_data_list([move_scene(s, angle=1.1 + i, shift=(2500.0, -1700.0)) for i, s in enumerate(scenes)])
    permuted = Batch.from_data_list([permute_scene(s, seed=i) for i, s in enumerate(scenes)])
    with torch.no_grad():
        ref, mov, per = net(base), net(moved), net(permuted)
    assert not torch.allclose(moved[AGENT].pos, base[AGENT].pos)
    for other in (mov, per):
        for key in ("loc", "var", "logits"):
            torch.testing.assert_close(other[key], ref[key], atol=1e-4, rtol=1e-4)


def test_interp_flag_input_dim():
    net = Descent(SMALL, hist_dim=7, fut_len=FUT, num_points=POINTS)
    out = net(Batch.from_data_list([random_scene(3, 10, seed=5, hist_dim=7), random_scene(2, 8, seed=6, hist_dim=7)]))
    assert out["loc"].shape == (2, SMALL.num_modes, FUT, 3)


def test_every_parameter_gets_a_gradient(scenes):
    """DDP without find_unused_parameters needs every parameter to reach the loss."""
    for name, a2s in [(n, False) for n in sorted(SCENE_ENCODERS)] + [("transformer_conv", True)]:
        net = Descent(dataclasses.replace(SMALL, scene_encoder=name, flat_history=name == "transformer_conv",
                                          agent_to_segment=a2s), 6, FUT, POINTS)
        batch = Batch.from_data_list(scenes)
        out = net(batch)
        idx = out["focal_index"]
        compute_losses(out, batch[AGENT].fut[idx], batch[AGENT].fut_mask[idx], LossConfig())["total"].backward()
        missing = [n for n, p in net.named_parameters() if p.grad is None]
        assert not missing, f"{name}: parameters without gradient: {missing}"


def test_last_layer_drops_relations_to_unread_node_types():
    from descent_pyg.model.scene_encoder import SceneEncoder

    enc = SceneEncoder(32, 4, 2, 0.0, output_types=(AGENT,))
    assert all(et[2] == AGENT for et in enc.relations[-1]) and len(enc.relations[0]) == 3
    assert set(enc.ffns[-1]) == {AGENT}


def test_missing_or_double_focal_is_reported(scenes):
    bad = scenes[0].clone()
    bad[AGENT].focal[:] = True
    with pytest.raises(DescentInputError, match="focal"):
        focal_index(Batch.from_data_list([scenes[1], bad]))


def test_loss_falls_when_overfitting_one_batch():
    torch.manual_seed(0)
    batch = Batch.from_data_list([random_scene(4, 20, seed=10 + i, fut_valid=40 if i == 0 else None) for i in range(4)])
    net = Descent(SMALL, hist_dim=6, fut_len=FUT, num_points=POINTS)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    cfg = LossConfig()
    idx = focal_index(batch)
    target, mask = batch[AGENT].fut[idx], batch[AGENT].fut_mask[idx]
    history = []
    for _ in range(50):
        losses = compute_losses(net(batch), target, mask, cfg)
        opt.zero_grad()
        losses["total"].backward()
        opt.step()
        history.append((float(losses["total"].detach()), float(losses["min_ade"])))
    (total0, ade0), (total1, ade1) = history[0], history[-1]
    assert total1 < total0 - 5.0, history[::10]
    assert ade1 < 0.3 * ade0, history[::10]


@pytest.mark.parametrize("flat", [False, True])
def test_agent_without_history_is_finite(flat):
    scene = random_scene(3, 10, seed=7)
    scene[AGENT].hist_mask[1] = False
    scene[AGENT].hist[1] = 0.0
    net = Descent(dataclasses.replace(SMALL, flat_history=flat), hist_dim=6, fut_len=FUT, num_points=POINTS).eval()
    tokens = net.motion(scene[AGENT].hist, scene[AGENT].hist_mask)
    assert bool(torch.isfinite(tokens).all()) and bool((tokens[1] == 0).all())
    assert bool(torch.isfinite(net(scene)["loc"]).all())


@pytest.mark.parametrize("anchor", [True, False])
def test_velocity_anchor_predicts_constant_velocity_when_the_head_is_silent(anchor):
    """With the location head's last layer zeroed, the anchored model predicts constant velocity along the
    focal heading (speed from the last history step); without the anchor it predicts standing still."""
    scene = random_scene(3, 12, seed=3)
    net = Descent(dataclasses.replace(SMALL, velocity_anchor=anchor), hist_dim=6, fut_len=FUT, num_points=POINTS).eval()
    last = net.decoder.heads.loc[-1]
    torch.nn.init.zeros_(last.weight)
    torch.nn.init.zeros_(last.bias)
    out = net(scene)
    focal = int(focal_index(scene)[0])
    speed = float(scene[AGENT].hist[focal, -1, 3])
    assert speed > 1.0
    steps = torch.arange(1, FUT + 1, dtype=torch.float32)
    expected_x = speed * steps if anchor else torch.zeros(FUT)
    for mode in range(SMALL.num_modes):
        assert torch.allclose(out["loc"][0, mode, :, 0], expected_x, atol=1e-4)
        assert torch.allclose(out["loc"][0, mode, :, 1:], torch.zeros(FUT, 2), atol=1e-6)


def test_segment_encoder_deduplication_is_exact_and_keeps_gradients():
    """Repeated point sets are encoded once; tokens and gradients equal the plain per-segment PointNet."""
    from descent_pyg.model.segment_encoder import SegmentEncoder

    torch.manual_seed(0)
    enc = SegmentEncoder(16)
    base = torch.randn(5, POINTS, 2) * 10
    points = base[torch.tensor([0, 1, 0, 2, 3, 1, 4, 0])].clone()
    out, ref = enc(points), enc.encode(points)
    assert out.shape == (8, 16) and torch.equal(out, ref)
    weights = torch.randn(8, 16)
    (out * weights).sum().backward()
    grad_dedupe = [p.grad.clone() for p in enc.parameters()]
    enc.zero_grad()
    (ref * weights).sum().backward()
    for g, p in zip(grad_dedupe, enc.parameters()):
        assert torch.allclose(g, p.grad, atol=1e-5)
    wanted = points.clone().requires_grad_(True)  # a gradient w.r.t. the points: no de-duplication
    enc(wanted).sum().backward()
    assert wanted.grad is not None and wanted.grad.shape == points.shape


def test_motion_encoder_encodes_each_distinct_history_once_in_evaluation():
    """A live tick repeats every agent's history once per focal scene: in evaluation the encoder runs on the
    distinct histories and the tokens equal the per-row encoder's; training keeps the per-row path."""
    from descent_pyg.model.motion_encoder import MotionEncoder

    torch.manual_seed(0)
    enc = MotionEncoder(6, 10, 16, 2, 1, 0.0, flat_history=True)
    base, mask = torch.randn(4, 10, 6), torch.rand(4, 10) > 0.3
    mask[3] = False  # an agent without history stays a zero token
    rows = torch.tensor([0, 1, 0, 2, 3, 1, 0, 3])
    calls = []
    enc.encode = (lambda f: (lambda h, m: calls.append(h.shape[0]) or f(h, m)))(enc.encode)
    enc.eval()
    with torch.no_grad():
        out = enc(base[rows], mask[rows])
        ref = MotionEncoder.encode(enc, base[rows], mask[rows])
    assert calls == [4]
    assert torch.allclose(out, ref, atol=1e-6) and bool((out[4] == 0).all())
    enc.train()
    enc(base[rows], mask[rows])
    assert calls == [4, 8]


def test_step_displacements_carry_lateral_motion_and_skip_absent_steps():
    """The motion encoder's extra inputs: per-step x/y displacement in 10 m units, 0 at the first step and next
    to absent steps; a 3 m lateral drift over the history is 0.1 per step where its position input is 0.01."""
    from descent_pyg.model.motion_encoder import step_displacements

    hist = torch.zeros(1, 4, 6)
    hist[0, :, 0] = torch.tensor([-30.0, -20.0, -10.0, 0.0])  # 10 m/s along x
    hist[0, :, 1] = torch.tensor([-3.0, -2.0, -1.0, 0.0])     # drifting 1 m/s to the left
    mask = torch.tensor([[True, True, False, True]])
    step = step_displacements(hist, mask)
    expected = torch.tensor([[[0.0, 0.0], [1.0, 0.1], [0.0, 0.0], [0.0, 0.0]]])
    assert torch.allclose(step, expected)


def test_current_segment_index_is_offset_per_scene_in_a_batch():
    """agent.cur_seg is per scene; current_segment_index points into the batch's segment nodes."""
    from descent_pyg.model.tokens import current_segment_index

    scenes = [random_scene(3, 10, seed=7), random_scene(4, 12, seed=8)]
    batch = Batch.from_data_list(scenes)
    got = current_segment_index(batch)
    expected = torch.cat([scenes[0][AGENT].cur_seg, torch.where(scenes[1][AGENT].cur_seg >= 0,
                                                                 scenes[1][AGENT].cur_seg + 10, scenes[1][AGENT].cur_seg)])
    assert torch.equal(got, expected)
    assert torch.equal(current_segment_index(scenes[1]), scenes[1][AGENT].cur_seg)


@pytest.mark.parametrize("cross", [False, True])
def test_attention_block_equals_multihead_attention_module(cross):
    """The block applies its ``nn.MultiheadAttention``'s weights through scaled-dot-product attention: the same
    output as the module itself, with and without a key padding mask, and the same gradients."""
    from descent_pyg.model.layers import AttentionBlock

    torch.manual_seed(0)
    block = AttentionBlock(16, 4, 0.0, cross=cross)
    q = torch.randn(3, 5, 16, requires_grad=True)
    kv = torch.randn(3, 7, 16) if cross else None
    pad = torch.zeros(3, 7 if cross else 5, dtype=torch.bool)
    pad[0, -2:] = True
    pad[2, 1:] = True  # one valid key only
    for mask in (None, pad):
        out = block(q, kv, key_padding_mask=mask)
        qn = block.norm_q(q)
        kvn = qn if kv is None else block.norm_kv(kv)
        ref = q + block.attn(qn, kvn, kvn, key_padding_mask=mask, need_weights=False)[0]
        assert torch.allclose(out, ref, atol=1e-5)
        g_out = torch.autograd.grad(out.square().sum(), block.attn.in_proj_weight)[0]
        g_ref = torch.autograd.grad(ref.square().sum(), block.attn.in_proj_weight)[0]
        assert torch.allclose(g_out, g_ref, atol=1e-4)


def test_agent_to_segment_edges_reverse_the_segment_to_agent_edges(scenes):
    """model.agent_to_segment: every (segment, to, agent) edge reversed in the batch, with the agent's pose seen from
    the segment; segment tokens then depend on the agents (without it they cannot); other encoders refuse it."""
    from descent_pyg.core.geometry_t import relative_pose_t
    from descent_pyg.core.keys import SEG_TO_AGENT, SEGMENT
    from descent_pyg.model.registry import build_scene_encoder
    from descent_pyg.model.scene_encoder import agent_to_segment_edges

    batch = Batch.from_data_list(scenes)
    index, attr = agent_to_segment_edges(batch)
    assert torch.equal(index, batch[SEG_TO_AGENT].edge_index.flip(0))
    a, s = int(index[0, 5]), int(index[1, 5])
    want = relative_pose_t(batch[AGENT].pos[a:a + 1], batch[AGENT].yaw[a:a + 1], batch[SEGMENT].pos[s:s + 1],
                           batch[SEGMENT].yaw[s:s + 1])
    torch.testing.assert_close(attr[5:6], want)

    changed = scenes[0].clone()
    other = int((~changed[AGENT].focal).nonzero()[0])
    changed[AGENT].hist[other] = changed[AGENT].hist[other].flip(0)  # another agent's history, not the map
    for a2s in (False, True):
        torch.manual_seed(0)
        net = Descent(dataclasses.replace(SMALL, agent_to_segment=a2s), 6, FUT, POINTS).eval()
        with torch.no_grad():
            seg = [net.scene(net.embed({AGENT: net.motion(d[AGENT].hist, d[AGENT].hist_mask),
                                         SEGMENT: net.segments(d[SEGMENT].points)}, d, focal_index(d)), d)[SEGMENT]
                   for d in (scenes[0], changed)]
        assert torch.allclose(seg[0], seg[1]) != a2s
    with pytest.raises(DescentInputError, match="agent_to_segment"):
        build_scene_encoder(dataclasses.replace(SMALL, scene_encoder="dense_attention", agent_to_segment=True), (AGENT, SEGMENT))
