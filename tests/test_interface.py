"""The correspondence interface: every offline model answers the whole contract, as a torch module.

A real photograph and a copy whose content moved by a known whole-pixel shift: every method gives
the right shapes and values consistent with each other (``forward`` = ``flow``, ``match`` = the flow
at the points, ...), and the flows that should recover the shift do (tolerances measured on these
pairs: DIS and Farneback median error <= 0.04 px, Doduo's network 2.5 px, the default Doduo (network + DIS
refinement) 0.0 px, zero flow 5.8 px).
"""
from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from fakes import FixedFlowModel, PatchPrior, TinyBackbone, shifted_pair, tiny_model

from doduo.conventions import upsample_flow
from doduo.interface import CorrespondenceModel
from doduo.results import FlowResult, MatchResult
from doduo.io import normalize, to_pair
from doduo.model import DoduoModel
from doduo.models.doduo_net import DoduoNet
from doduo.models.network import FlowNetwork, ImageState, NetOutput
from doduo.models.semantic_flow import SemanticFlowNet

# (name, doduo.load options, the model's display name, whether its result has the coarse grid)
OFFLINE = {"zero": ("zero", {}, "zero", False), "dis": ("dis", {}, "dis", False), "farneback": ("farneback", {}, "farneback", False),
           "dinov2-softargmax": ("dinov2-softargmax", {}, "dinov2-softargmax", True),
           "doduo": ("doduo", {}, "doduo+dis", True), "doduo-network": ("doduo", {"refine": None}, "doduo", True)}
SHIFT = (5, 3)  # (dx, dy): not whole 1/8 cells
H, W = 96, 128  # multiples of 16: every model runs at the input size
POINTS = torch.tensor([[40.0, 30.0], [64.0, 48.0], [90.0, 60.0], [50.0, 70.0]])  # interior, integer pixels
# median |flow - SHIFT| in the interior must be below this (measured: dis 0.04, farneback 0.004, doduo 0.0,
# doduo's network 2.5)
SHIFT_TOLERANCE = {"dis": 0.2, "farneback": 0.2, "doduo": 0.2, "doduo-network": 3.5}


@pytest.fixture(scope="module")
def pair() -> tuple[np.ndarray, np.ndarray]:
    return shifted_pair(H, W, SHIFT)


def _at(flow: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Flow [1, 2, H, W] at integer points [N, 2] -> [N, 2]."""
    return flow[0][:, p[:, 1].long(), p[:, 0].long()].t()


def _interior_error(flow: torch.Tensor, shift) -> torch.Tensor:
    inner = flow[0, :, 24:-24, 24:-24]  # [2, h, w], away from the borders the shift uncovers
    return (inner - torch.tensor(shift, dtype=torch.float32).view(2, 1, 1)).norm(dim=0)


@pytest.mark.parametrize("name", OFFLINE)
def test_every_offline_model_answers_the_whole_interface(name, loaded_model, pair):
    load_name, options, shown, has_grid = OFFLINE[name]
    model = loaded_model(load_name, **options)
    a, b = pair
    assert isinstance(model, CorrespondenceModel) and isinstance(model, nn.Module) and not model.training
    assert model.name == shown

    flow = model.flow(a, b)  # [1, 2, H, W]
    assert flow.shape == (1, 2, H, W) and flow.dtype == torch.float32 and not flow.requires_grad
    with torch.no_grad():
        assert torch.equal(model(a, b), flow)  # forward is the flow

    res = model.predict(a, b)
    assert isinstance(res, FlowResult) and torch.equal(res.flow, flow) and res.working_size == (H, W)
    assert (res.coarse_flow is not None) == has_grid
    if has_grid:  # the 1/8 grid in input pixels, with its peak probability and candidate matching
        assert res.coarse_flow.shape == (1, 2, H // 8, W // 8) and res.stride == (8.0, 8.0)
        assert res.peak_probability.shape == (1, H // 8, W // 8) and res.matching is not None
        assert res.matching.flow.shape == (1, (H // 8) * (W // 8), 2)
    assert res.confidence.shape == (1, H, W) and res.visible.shape == (1, H, W) and res.visible.dtype == torch.bool
    assert float(res.confidence.min()) >= 0 and float(res.confidence.max()) <= 1

    m = model.match(a, b, POINTS)
    assert isinstance(m, MatchResult) and m.points.shape == (4, 2) and m.confidence.shape == (4,)
    # the confidence and visibility of the result at each (integer) point, not merely numbers in [0, 1]
    at = (0, POINTS[:, 1].long(), POINTS[:, 0].long())
    torch.testing.assert_close(m.confidence, res.confidence[at], atol=2e-3, rtol=0)
    assert torch.equal(m.visible, res.visible[at])
    torch.testing.assert_close(m.points, POINTS + _at(flow, POINTS), atol=1e-4, rtol=0)  # the flow at the points
    again = model.match_from(res, POINTS)
    torch.testing.assert_close(again.points, m.points, atol=1e-4, rtol=0)
    torch.testing.assert_close(again.confidence, m.confidence, atol=1e-6, rtol=0)

    fwd, bwd = model.predict_bidirectional(a, b)
    torch.testing.assert_close(fwd.flow, flow, atol=1e-3, rtol=0)
    torch.testing.assert_close(bwd.flow, model.flow(b, a), atol=1e-3, rtol=0)

    frames = list(model.match_frames(a, [b, a], POINTS))
    assert len(frames) == 2
    for got, frame in zip(frames, (b, a)):
        want = model.match(a, frame, POINTS)
        torch.testing.assert_close(got.points, want.points, atol=1e-3, rtol=0)
        torch.testing.assert_close(got.confidence, want.confidence, atol=1e-4, rtol=0)

    (there, back), = model.match_frames_with_backward(a, [b], POINTS)
    torch.testing.assert_close(there.points, m.points, atol=1e-3, rtol=0)
    torch.testing.assert_close(back.points, model.match(b, a, there.points).points, atol=1e-3, rtol=0)

    if name == "zero":
        assert not flow.any() and torch.equal(m.points, POINTS)
    if name in SHIFT_TOLERANCE:
        tol = SHIFT_TOLERANCE[name]
        assert float(_interior_error(flow, SHIFT).median()) < tol
        assert float(_interior_error(bwd.flow, (-SHIFT[0], -SHIFT[1])).median()) < tol
        assert float((m.points - POINTS - torch.tensor(SHIFT, dtype=torch.float32)).norm(dim=1).median()) < tol


def test_loaded_model_is_a_module_with_the_networks_state(loaded_model):
    model = loaded_model("doduo")  # the refinement stage has no tensors: the state is the network's
    sd = model.state_dict()
    net_sd = model.net.state_dict()
    assert len(sd) == len(net_sd) > 0 and set(sd) == {f"net.{k}" for k in net_sd}
    assert all(torch.equal(sd[f"net.{k}"], v) for k, v in net_sd.items())
    assert dict(model.named_children()) == {"net": model.net}
    for baseline in ("zero", "dis", "farneback"):
        assert loaded_model(baseline).state_dict() == {} and not list(loaded_model(baseline).parameters())


def test_to_and_devices():
    model = FixedFlowModel((1.0, 2.0))
    assert model.to("cpu") is model and model.device == torch.device("cpu")
    assert model.to(torch.device("cpu")) is model and model.cpu() is model
    for bad in ("cuda:7", "bogus"):
        with pytest.raises(ValueError) as exc:
            model.to(bad)
        assert "\n" not in str(exc.value) and bad in str(exc.value)
    with pytest.raises(ValueError, match="bf16"):
        model.to(torch.float16)
    assert model.to(torch.float32) is model


def test_hooks_train_mode_and_gradients():
    torch.manual_seed(0)
    model = DoduoModel(DoduoNet(TinyBackbone(), candidate_ratio=0.25))
    a, b = shifted_pair(64, 96, SHIFT)
    seen: list = []
    h1 = model.register_forward_hook(lambda mod, args, out: seen.append(("model", out.shape)))
    h2 = model.net.unimatch.transformer.register_forward_hook(lambda mod, args, out: seen.append(("transformer", None)))
    with torch.no_grad():
        flow = model(a, b)
    assert seen == [("transformer", None), ("model", (1, 2, 64, 96))]
    seen.clear()
    model.predict(a, b)
    assert seen == [("transformer", None)]  # predict does not call forward; the network's modules still run hooked
    h1.remove()
    h2.remove()

    model.train()  # allowed: the network trains, the frozen prior stays in eval mode
    assert model.training and model.net.training and not model.net.dino.training
    assert not model.predict(a, b).flow.requires_grad  # predict and flow run under no_grad in any mode
    out = model(a, b)  # forward follows the caller's grad mode
    assert out.requires_grad
    out.abs().mean().backward()
    assert any(p.grad is not None and bool(p.grad.abs().sum() > 0) for p in model.net.unimatch.parameters())
    model.eval()
    assert not model.training and not model.net.training
    torch.testing.assert_close(model.flow(a, b), flow, atol=0, rtol=0)


def test_torch_compile_runs_the_model_as_a_module():
    model = tiny_model()
    a, b = shifted_pair(64, 96, (16, 8))
    with torch.no_grad():
        eager = model(a, b)
        compiled = torch.compile(model, backend="eager")(a, b)  # graph breaks at the data-dependent candidate set
    torch.testing.assert_close(compiled, eager, atol=1e-5, rtol=0)


@pytest.mark.slow
def test_torch_compile_of_doduo_and_its_network():
    torch.manual_seed(0)
    model = DoduoModel(DoduoNet(TinyBackbone(), candidate_ratio=0.25))
    a, b = shifted_pair(64, 96, SHIFT)
    x, y = (normalize(t) for t in to_pair(a, b))
    with torch.no_grad():
        torch.testing.assert_close(torch.compile(model, backend="eager")(a, b), model(a, b), atol=1e-5, rtol=0)
        out, ref = torch.compile(model.net, backend="eager")(x, y), model.net(x, y)
    torch.testing.assert_close(out.flow, ref.flow, atol=1e-5, rtol=0)


@pytest.mark.parametrize("make", [lambda: DoduoNet(TinyBackbone(), candidate_ratio=0.25),
                                  lambda: DoduoNet(None, upsampler="convex"),
                                  lambda: SemanticFlowNet(PatchPrior(), candidate_ratio=0.01)],
                         ids=["doduo", "doduo-convex-no-prior", "semantic"])
def test_networks_implement_the_flow_network_protocol(make):
    torch.manual_seed(0)
    net = make().eval()
    assert isinstance(net, FlowNetwork)
    a, b = shifted_pair(64, 96, (8, 8))
    x, y = (normalize(t) for t in to_pair(a, b))  # [1, 3, 64, 96]
    with torch.no_grad():
        sa, sb = net.encode_image(x), net.encode_image(y, sem=net.semantic(y))
        out = net.match_states(sa, sb, upsample=True)
        fwd, bwd = net.match_states(sa, sb, upsample=False, bidirectional=True)
    assert isinstance(sa, ImageState) and isinstance(out, NetOutput)
    assert out.flow.shape == (1, 2, 64, 96) and out.flow_cells.shape == (1, 2, 8, 12)
    assert (net.dino is None) == (sa.sem is None)
    torch.testing.assert_close(out.matching.flow.transpose(1, 2).reshape(1, 2, 8, 12), out.flow_cells)
    torch.testing.assert_close(fwd.flow_cells, out.flow_cells, atol=1e-5, rtol=0)
    assert fwd.flow is None and bwd.flow_cells.shape == (1, 2, 8, 12)
    # bilinear upsampling of the 1/8 flow (the convex upsampler starts as exactly that)
    torch.testing.assert_close(out.flow, upsample_flow(out.flow_cells, 8), atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="multiples of 16"):
        net.check_size(40, 96)


def test_doduo_model_checks_its_network():
    with pytest.raises(TypeError, match="lacks dino, candidate_ratio, upsampler.*FlowNetwork"):
        DoduoModel(nn.Linear(2, 2))
    assert not isinstance(nn.Linear(2, 2), FlowNetwork)


def test_generic_defaults_of_a_model_that_only_implements_predict_batch():
    model = FixedFlowModel((2.0, -1.0))
    img = np.zeros((20, 30, 3), np.uint8)
    fwd, bwd = model.predict_bidirectional(img, img)  # two predict calls
    assert torch.equal(fwd.flow, bwd.flow) and fwd.flow.shape == (1, 2, 20, 30) and bool((fwd.flow[:, 0] == 2).all())
    p = torch.tensor([[3.0, 4.0], [10.0, 12.0]])
    got = list(model.match_frames(img, [img] * 3, p))
    assert len(got) == 3 and all(torch.equal(g.points, p + torch.tensor([2.0, -1.0])) for g in got)
    (there, back), = model.match_frames_with_backward(img, [img], p)
    torch.testing.assert_close(back.points, p + torch.tensor([4.0, -2.0]))  # the fixed flow applied twice
    assert torch.equal(model(img, img), model.flow(img, img))


def test_match_frames_count_is_the_frames_count_for_doduo(loaded_model, pair):
    a, b = pair
    model = loaded_model("doduo")
    assert [r.points.shape for r in model.match_frames(a, iter([b] * 5), POINTS)] == [(4, 2)] * 5  # frame_batch 4 + 1
