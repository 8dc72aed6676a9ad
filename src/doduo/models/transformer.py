"""Self/cross-attention feature transformer with split-window (Swin-style, 2x2) attention.

Layout and semantics follow the official UniMatch/Doduo transformer: 6 blocks of
[self-attention (no FFN), cross-attention + FFN]; single head, d = 128; windows shifted by half
a window every other block with a -100 mask across the wrapped regions. Attention runs through
``scaled_dot_product_attention``; tokens are kept in window-major order (:func:`window_order`) so
windows are views, not copies, and the grid is permuted once per change of window layout.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def split_windows(x: torch.Tensor, splits: int) -> torch.Tensor:
    """[B, H, W, C] -> [B*s*s, H/s, W/s, C] (window order: batch, window row, window column)."""
    b, h, w, c = x.shape
    x = x.view(b, splits, h // splits, splits, w // splits, c).permute(0, 1, 3, 2, 4, 5)
    return x.reshape(b * splits * splits, h // splits, w // splits, c)


def shifted_window_mask(h: int, w: int, splits: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """Additive mask [s*s, (h/s)*(w/s), (h/s)*(w/s)]: -100 between tokens of different wrapped regions."""
    wh, ww = h // splits, w // splits
    sh, sw = wh // 2, ww // 2
    region = torch.zeros(1, h, w, 1, device=device)
    cnt = 0
    for hs in (slice(0, -wh), slice(-wh, -sh), slice(-sh, None)):
        for ws in (slice(0, -ww), slice(-ww, -sw), slice(-sw, None)):
            region[:, hs, ws, :] = cnt
            cnt += 1
    win = split_windows(region, splits).view(-1, wh * ww)  # [s*s, N]
    return (win[:, None, :] != win[:, :, None]).to(dtype).mul_(-100.0)  # [s*s, N, N], one float buffer


def window_order(h: int, w: int, splits: int, shift: bool, device=None) -> torch.Tensor:
    """Token permutation into window-major order: ``x[:, order]`` lays [B, h*w, C] tokens out as
    [B, s*s windows, (h/s)*(w/s), C] (windows of the grid rolled by minus half a window when
    ``shift``), the layout in which split-window attention is a plain batched attention.

    Every other operation of the transformer acts on each token alone, so the transformer can run
    in this layout and permute only when the window grid changes (see :class:`FeatureTransformer`).
    """
    idx = torch.arange(h * w, device=device).view(1, h, w, 1)  # natural (row-major) token index
    if shift:
        idx = torch.roll(idx, shifts=(-((h // splits) // 2), -((w // splits) // 2)), dims=(1, 2))
    return split_windows(idx, splits).reshape(-1)  # [h*w]


def window_attention(q: torch.Tensor, k: torch.Tensor, v: torch.Tensor, splits: int,
                     mask: torch.Tensor | None) -> torch.Tensor:
    """Single-head attention inside windows. q, k, v: [B, h*w, C] in window-major order (see
    :func:`window_order`); ``mask``: additive [s*s, N, N] or None. Returns [B, h*w, C], same order."""
    b, hw, c = q.shape
    q, k, v = (t.view(b, splits * splits, hw // (splits * splits), c) for t in (q, k, v))  # [B, s*s, N, C]
    attn_mask = None if mask is None else mask.to(q.dtype)[None]  # [1, s*s, N, N], broadcast over the batch
    out = F.scaled_dot_product_attention(q, k, v, attn_mask=attn_mask)  # [B, s*s, N, C]
    return out.view(b, hw, c)


class TransformerLayer(nn.Module):
    """Attention (+ optional FFN on [x, message]) with post-LayerNorm and a residual."""

    def __init__(self, d_model: int = 128, ffn: bool = True, expansion: int = 4):
        super().__init__()
        self.q_proj = nn.Linear(d_model, d_model, bias=False)
        self.k_proj = nn.Linear(d_model, d_model, bias=False)
        self.v_proj = nn.Linear(d_model, d_model, bias=False)
        self.merge = nn.Linear(d_model, d_model, bias=False)
        self.norm1 = nn.LayerNorm(d_model)
        self.ffn = ffn
        if ffn:
            d = 2 * d_model
            self.mlp = nn.Sequential(nn.Linear(d, d * expansion, bias=False), nn.GELU(), nn.Linear(d * expansion, d_model, bias=False))
            self.norm2 = nn.LayerNorm(d_model)

    def forward(self, source: torch.Tensor, target: torch.Tensor, splits: int, mask: torch.Tensor | None) -> torch.Tensor:
        """source, target: [B, H*W, C] in window-major order -> [B, H*W, C], same order."""
        msg = window_attention(self.q_proj(source), self.k_proj(target), self.v_proj(target), splits, mask)
        msg = self.norm1(self.merge(msg))  # [B, H*W, C]
        if self.ffn:
            msg = self.norm2(self.mlp(torch.cat([source, msg], dim=-1)))  # [B, H*W, C]
        return source + msg


class TransformerBlock(nn.Module):
    """Self-attention then cross-attention + FFN."""

    def __init__(self, d_model: int = 128):
        super().__init__()
        self.self_attn = TransformerLayer(d_model, ffn=False)
        self.cross_attn_ffn = TransformerLayer(d_model, ffn=True)

    def forward(self, source, target, splits, mask):
        source = self.self_attn(source, source, splits, mask)
        return self.cross_attn_ffn(source, target, splits, mask)


class FeatureTransformer(nn.Module):
    """Correlate two feature maps [B, C, h, w] -> two refined maps [B, C, h, w]."""

    def __init__(self, num_layers: int = 6, d_model: int = 128, splits: int = 2):
        super().__init__()
        self.layers = nn.ModuleList([TransformerBlock(d_model) for _ in range(num_layers)])
        self.splits = splits

    def forward(self, f0: torch.Tensor, f1: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        b, c, h, w = f0.shape
        s = self.splits
        if h % s or w % s:
            raise ValueError(f"feature grid {h}x{w} must be divisible by {s}: image H and W must be multiples of {8 * s}")
        mask = shifted_window_mask(h, w, s, device=f0.device, dtype=f0.dtype) if s > 1 else None
        x = torch.cat([f0, f1], 0).flatten(2).transpose(1, 2)  # [2B, h*w, C], natural order
        # Blocks alternate plain and shifted windows; tokens stay in the current block's
        # window-major order and are permuted only when the window grid changes.
        orders = {shift: window_order(h, w, s, shift, f0.device) for shift in (False, True)}
        inverse = {shift: torch.argsort(order) for shift, order in orders.items()}
        current = False if s == 1 else None  # layout of x: None = natural, else the shift flag
        for i, layer in enumerate(self.layers):
            shift = s > 1 and i % 2 == 1
            if shift != current:
                x = x[:, orders[shift] if current is None else inverse[current][orders[shift]]]  # this block's order
                current = shift
            partner = torch.cat(x.chunk(2, 0)[::-1], 0)  # [2B, h*w, C]: the other image of each pair
            x = layer(x, partner, s, mask if shift else None)
        if s > 1:
            x = x[:, inverse[current]]  # [2B, h*w, C], natural order
        out = x.transpose(1, 2).reshape(2 * b, c, h, w)  # [2B, C, h, w]
        return out[:b], out[b:]
