"""Export of the flow network (torch.export exact; ONNX checked with onnxruntime, slow)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import doduo
from doduo.deploy import export_model
from doduo.io import normalize, to_batch


def _inputs(reference):
    a = normalize(to_batch(reference["a_src"][:64, :80]))
    b = normalize(to_batch(reference["a_dst"][:64, :80]))
    return a, b


def test_torch_export_reproduces_eager_flow(tmp_path, official_ckpt, reference):
    model = doduo.load(str(official_ckpt))
    path = export_model(model, (64, 80), tmp_path / "doduo.pt2", fmt="torch")
    prog = torch.export.load(str(path))
    a, b = _inputs(reference)
    with torch.no_grad():
        out = model.net(a, b)
        flow, flow_cells = prog.module()(a, b)
        torch.testing.assert_close(flow, out.flow, atol=1e-5, rtol=0)
        torch.testing.assert_close(flow_cells, out.flow_cells, atol=1e-6, rtol=0)
    assert model.net.widen_ties  # restored after export


@pytest.mark.slow
def test_onnx_export_runs_in_onnxruntime(tmp_path, official_ckpt, reference):
    ort = pytest.importorskip("onnxruntime")
    model = doduo.load(str(official_ckpt))
    path = export_model(model, (64, 80), tmp_path / "doduo.onnx")
    a, b = _inputs(reference)
    out = ort.InferenceSession(str(path)).run(["flow"], {"src": a.numpy(), "dst": b.numpy()})[0]
    with torch.no_grad():
        ref = model.net(a, b).flow.numpy()
    assert np.abs(out - ref).max() < 1e-2  # onnxruntime kernels round differently (~3e-3 px seen)


def test_export_of_a_bf16_features_model_is_float32_and_restores_the_setting(tmp_path, official_ckpt, reference):
    model = doduo.load(str(official_ckpt), bf16="features")
    path = export_model(model, (64, 80), tmp_path / "doduo.pt2", fmt="torch")
    assert model.net.features_bf16  # restored after export
    a, b = _inputs(reference)
    with torch.no_grad():
        flow, _ = torch.export.load(str(path)).module()(a, b)
        model.net.features_bf16 = False
        ref = model.net(a, b).flow  # the float32 network
    torch.testing.assert_close(flow, ref, atol=1e-5, rtol=0)


def test_torch_export_of_a_network_with_the_updater(tmp_path):
    """The learned local update and mode seeking (grid_sample windows of the correlation pyramid) export and match the
    eager flow."""
    from doduo.model import DoduoModel
    from doduo.models.doduo_net import DoduoNet

    torch.manual_seed(0)
    net = DoduoNet(None, updater="local")
    with torch.no_grad():
        net.updater.head[-1].weight.normal_(0, 0.01)  # not the identity, so the updater's output is checked
    model = DoduoModel(net, mode_seeking=(2, 3))
    path = export_model(model, (64, 80), tmp_path / "updated.pt2", fmt="torch")
    a, b = torch.randn(1, 3, 64, 80), torch.randn(1, 3, 64, 80)
    with torch.no_grad():
        out = net(a, b)
        flow, flow_cells = torch.export.load(str(path)).module()(a, b)
    raw = out.matching.flow.transpose(1, 2).reshape(1, 2, 8, 10)  # [1, 2, h, w] the soft-argmax before the update
    assert float((out.flow_cells - raw).abs().max()) > 1e-3
    torch.testing.assert_close(flow_cells, out.flow_cells, atol=1e-5, rtol=0)
    torch.testing.assert_close(flow, out.flow, atol=1e-4, rtol=0)
