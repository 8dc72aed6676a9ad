"""The training loop: data -> frozen features -> network -> losses -> AdamW, with resumable state.

>>> from doduo.train import load_config, Trainer
>>> Trainer(load_config("configs/default.yaml", ["optim.steps=10"])).run()

One optimizer step per global batch. Every ``checkpoint_every`` steps, at the end, and when the
process gets SIGTERM / SIGINT (after finishing the current step) the full state is written
atomically to ``<out_dir>/last.pt``; ``run(resume=True)`` continues from it and ends where an
uninterrupted run ends. Under ``torchrun`` the model is wrapped in DDP; only rank 0 writes files.
"""
from __future__ import annotations

import contextlib
import signal
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel
from torch.utils.data import DataLoader, Dataset

from ..io import normalize
from ..precision import emulated_bf16, emulated_bf16_notice
from .cache import FeatureCache, weights_hash
from .resume_state import CKPT_NAME, load_checkpoint, save_checkpoint
from .config import TrainConfig, validate
from .data import PositionSampler, one_hot_segments
from ..distributed import DistInfo, all_reduce_mean, any_rank, barrier, cleanup, init_distributed
from .network import build_network
from .release import save_trained_weights
from .features import SemanticProvider
from .run_log import MetricsLog
from .motion import moving_masks_batch
from .losses import flow_loss, surface_weights
from .objective import compute_losses
from .run_folder import check_run_folder, start_run_folder
from .schedule import lr_factor
from .segment import FeatureSegmenter
from .media import Clip, discover_clips
from .synthetic_data import training_dataset

LOGGED = ("loss", "photometric", "featuremetric", "distance_consistency", "smoothness", "visible_fraction",
          "flow_loss", "flow_epe", "synthetic", "distill_loss", "distill_labelled")


def _ignore_interrupts(worker_id: int) -> None:  # noqa: ARG001 - DataLoader worker_init_fn
    """Workers leave Ctrl-C / SIGTERM to the main process, which checkpoints before stopping."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def resolve_amp(amp: str, device: torch.device) -> Optional[torch.dtype]:
    """Autocast dtype for ``amp`` (auto: fp16 on CUDA, bf16 on a CPU where it is native, else fp32; none: fp32)."""
    table = {"none": None, "fp32": None, "bf16": torch.bfloat16, "fp16": torch.float16}
    if amp == "auto":
        if device.type == "cuda":
            return torch.float16
        return None if emulated_bf16(device) else torch.bfloat16
    if amp not in table:
        raise ValueError(f"unknown amp {amp!r}; use auto, none, bf16 or fp16")
    if table[amp] is torch.float16 and device.type != "cuda":
        raise ValueError("amp=fp16 needs CUDA; use amp=bf16 on CPU")
    if table[amp] is torch.bfloat16 and emulated_bf16(device):
        warnings.warn(emulated_bf16_notice("amp=bf16") + "; amp=auto or amp=none trains in float32", stacklevel=2)
    return table[amp]


def make_loader(dataset: Dataset, cfg: TrainConfig, start: int, rank: int = 0, world: int = 1) -> DataLoader:
    """The batches of one rank from optimizer step ``start`` on: its slice of every global batch."""
    sampler = PositionSampler(start, cfg.optim.steps, cfg.data.batch_size, rank, world)
    return DataLoader(dataset, batch_size=cfg.data.batch_size, sampler=sampler, num_workers=cfg.data.num_workers,
                      worker_init_fn=_ignore_interrupts if cfg.data.num_workers > 0 else None)


class Trainer:
    """Runs one training configuration.

    Args:
        cfg: the resolved configuration.
        net: the network (default: :func:`build_network`); must return ``flow``, ``flow_cells``,
            ``corr_max`` from ``net(src, dst, sem_src=, sem_dst=)``.
        backbone: the frozen semantic backbone (default: the net's prior or ``cfg.model.backbone``).
        clips: training clips (default: :func:`discover_clips` on ``cfg.data``).
    """

    def __init__(self, cfg: TrainConfig, net: Optional[nn.Module] = None, backbone: Optional[nn.Module] = None,
                 clips: Optional[Sequence[Clip]] = None) -> None:
        self.cfg = validate(cfg)
        self.info: DistInfo = init_distributed(cfg.device)
        if cfg.threads > 0:
            torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)  # same initial weights on every rank
        if net is None:
            net, backbone = build_network(cfg, backbone)
        elif backbone is None:
            backbone = getattr(net, "dino", None)
        if backbone is None:
            raise ValueError("a semantic backbone is needed for the feature-metric loss and the prior")
        self.net = net.to(self.info.device)
        self.backbone = backbone.to(self.info.device).eval()
        if clips is not None:
            self.clips = list(clips)
        elif cfg.data.videos or cfg.data.frame_dirs or cfg.synthetic.ratio < 1.0:
            self.clips = discover_clips(cfg.data.videos, cfg.data.frame_dirs, cfg.data.frame_rate)
        else:
            self.clips = []
        self.out_dir = Path(cfg.out_dir)
        self.amp = resolve_amp(cfg.amp, self.info.device)
        self.teacher = None
        if cfg.loss.distill > 0:
            from .distill import Teacher

            self.teacher = Teacher(cfg.loss.teacher or cfg.model.init, self.info.device, cfg.loss.distill_round_trip)
        self._stop = False

    # ------------------------------------------------------------------ setup
    def _optimizer(self) -> tuple[torch.optim.Optimizer, torch.optim.lr_scheduler.LambdaLR]:
        o = self.cfg.optim
        params = [p for p in self.net.parameters() if p.requires_grad]
        opt = torch.optim.AdamW(params, lr=o.lr, betas=tuple(o.betas), weight_decay=o.weight_decay)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: lr_factor(s, o))
        return opt, sched

    def _provider(self) -> SemanticProvider:
        d = self.cfg.data
        cache = None
        if d.cache_dir and self.cfg.model.prior_bf16:
            raise ValueError("model.prior_bf16 with data.cache_dir: the cache holds fp32 tokens; drop one of the two")
        if d.cache_dir:
            cache = FeatureCache(d.cache_dir, self.cfg.model.backbone, weights_hash(self.backbone))
        seg = FeatureSegmenter(clusters=d.kmeans_clusters, max_segments=d.max_segments, seed=self.cfg.seed)
        bf16 = self.cfg.model.prior_bf16
        if bf16 and emulated_bf16(self.info.device):
            warnings.warn(emulated_bf16_notice("model.prior_bf16") + "; the prior runs in float32", stacklevel=2)
            bf16 = False
        return SemanticProvider(self.backbone, cache, seg, bf16=bf16)

    def _on_signal(self, signum, frame) -> None:  # noqa: ARG002 - signal handler signature
        self._stop = True

    @contextlib.contextmanager
    def _signals(self):
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    # ------------------------------------------------------------------ step
    def _autocast(self):
        dev = self.info.device
        return torch.autocast(dev.type, dtype=self.amp) if self.amp is not None else contextlib.nullcontext()

    def _synthetic_losses(self, model: nn.Module, provider: SemanticProvider, batch: dict) -> dict[str, torch.Tensor]:
        """Supervised terms of a synthetic batch (exact flow); the paper's terms are not computed (empty in the log)."""
        dev = self.info.device
        src, dst = normalize(batch["src"].to(dev)), normalize(batch["dst"].to(dev))  # [B, 3, H, W]
        prior = self.cfg.model.semantic_prior
        tok = provider.compute(torch.cat([src, dst], 0)) if prior else None  # [2B, h*w, C']
        b = src.shape[0]
        with self._autocast():
            out = model(src, dst, sem_src=None if tok is None else tok[:b], sem_dst=None if tok is None else tok[b:])
        gt, valid = batch["flow"].to(dev), batch["valid"].to(dev)  # [B, 2, H, W], [B, H, W]
        balance = self.cfg.loss.surface_balance
        weights = surface_weights(batch["surface"].to(dev), valid, balance) if balance > 0 else None  # [B, H, W], [B, h, w]
        loss = flow_loss(out.flow.float(), out.flow_cells.float(), gt, valid, batch["flow_cells"].to(dev),
                         batch["valid_cells"].to(dev), weights=weights).mean()
        with torch.no_grad():
            epe = ((out.flow.float() - gt).norm(dim=1) * valid).sum() / valid.sum().clamp(min=1)
        return {"loss": self.cfg.loss.flow * loss, "flow_loss": loss.detach(), "flow_epe": epe,
                "synthetic": loss.new_tensor(1.0)}

    def _losses(self, model: nn.Module, provider: SemanticProvider, batch: dict) -> dict[str, torch.Tensor]:
        if "flow" in batch:
            return self._synthetic_losses(model, provider, batch)
        dev = self.info.device
        src01, dst01 = batch["src"].to(dev), batch["dst"].to(dev)  # [B, 3, H, W]
        src, dst = normalize(src01), normalize(dst01)
        b, _, hh, ww = src.shape
        h, w = hh // 8, ww // 8
        tok_s, entries = provider.tokens(batch["src_key"], src)  # [B, h*w, C']
        tok_d, _ = provider.tokens(batch["dst_key"], dst)
        ids = batch["seg"].to(dev)  # [B, H, W]
        need = [i for i, has in enumerate(batch["has_seg"].tolist()) if not has]
        if need and self.cfg.loss.visible in ("topk", "topk+motion"):
            ids = ids.clone()
            ids[need] = provider.segments([batch["src_key"][i] for i in need], src01[need], tok_s[need],
                                          [entries[i] for i in need])
        segs = one_hot_segments(ids, self.cfg.data.max_segments)  # [B, N, H, W]
        if self.cfg.data.min_segment_area > 0:
            keep = segs.mean(dim=(-2, -1)) >= self.cfg.data.min_segment_area  # [B, N]
            segs = segs * keep[..., None, None]
        prior = self.cfg.model.semantic_prior
        with self._autocast():
            out = model(src, dst, sem_src=tok_s if prior else None, sem_dst=tok_d if prior else None)
            bwd = None
            if self.cfg.loss.visible == "cycle":
                bwd = model(dst, src, sem_src=tok_d if prior else None, sem_dst=tok_s if prior else None).flow
        sem_s = tok_s.transpose(1, 2).reshape(b, -1, h, w)  # [B, C', h, w]
        sem_d = tok_d.transpose(1, 2).reshape(b, -1, h, w)
        moving = moving_masks_batch(src01, dst01) if self.cfg.loss.visible == "topk+motion" else None  # [B, H, W]
        terms = compute_losses(self.cfg.loss, src, dst, out.flow, out.flow_cells, out.corr_max, segs, sem_s, sem_d, bwd,
                               moving)
        terms["synthetic"] = terms["loss"].new_tensor(0.0)
        if self.teacher is not None:  # label-free self-training: the teacher's consistent flow as the target
            t = self.teacher.targets(src01, dst01)
            d = flow_loss(out.flow.float(), out.flow_cells.float(), t["flow"], t["valid"], t["flow_cells"], t["valid_cells"]).mean()
            terms["loss"] = terms["loss"] + self.cfg.loss.distill * d
            terms["distill_loss"], terms["distill_labelled"] = d.detach(), t["valid"].float().mean()
        return terms

    # ------------------------------------------------------------------ run
    def run(self, resume: bool = False, overwrite: bool = False, allow_config_change: bool = False) -> Path:
        """Train until ``optim.steps`` (or a signal); returns the run folder.

        Args:
            resume: continue the run in ``out_dir`` from its ``last.pt``; its config must equal the
                one the run was trained with (see :mod:`doduo.train.run_folder`).
            overwrite: start afresh in a folder that holds a run, deleting that run's files.
            allow_config_change: with ``resume``, go on with a config that differs from the record
                (written beside it as ``config.resume_step{N}.yaml``).
        """
        state = self._start(resume, overwrite, allow_config_change)
        try:
            with self._signals():
                for batch in state.loader:
                    stats = self._train_step(state, batch)
                    self._log(state, stats)
                    self._save_snapshot(state.step)
                    stop = self._stop_requested()  # every rank stops at the same step
                    if self._checkpoint_due(state.step) or stop:
                        self._save_checkpoint(state)
                    if stop:
                        break
        finally:
            state.close()
        if state.step >= self.cfg.optim.steps:
            self._save_final_weights(state.step)
        barrier(self.info)
        cleanup(self.info)
        return self.out_dir

    def _start(self, resume: bool, overwrite: bool, allow_config_change: bool) -> _RunState:
        """Check and prepare the run folder, restore ``last.pt`` when resuming, build what the loop needs."""
        cfg, info = self.cfg, self.info
        ckpt_path = self.out_dir / CKPT_NAME
        if resume and not ckpt_path.is_file():
            raise FileNotFoundError(f"--resume: no checkpoint at {ckpt_path}; start the run without --resume")
        changes = check_run_folder(self.out_dir, cfg, resume, overwrite, allow_config_change)
        opt, sched = self._optimizer()
        step = 0
        if resume:
            step = int(load_checkpoint(ckpt_path, self.net, opt, sched)["step"])
        if info.is_main:
            start_run_folder(self.out_dir, cfg, resume, overwrite, changes, step)
        barrier(info)
        model: nn.Module = self.net
        if info.distributed:
            ids = [info.device.index] if info.device.type == "cuda" else None
            model = DistributedDataParallel(self.net, device_ids=ids)
        scaler = torch.amp.GradScaler("cuda") if self.amp is torch.float16 else None
        loader = make_loader(training_dataset(self.clips, cfg.data, cfg.synthetic, cfg.seed, info.size), cfg, step,
                             info.rank, info.size)
        provider = self._provider()
        log = MetricsLog(self.out_dir, tensorboard=True) if info.is_main else None
        if log is not None:
            log.truncate_after(step)
        bar = None
        if info.is_main and cfg.progress:
            from tqdm import tqdm

            bar = tqdm(total=cfg.optim.steps, initial=step, desc="train", dynamic_ncols=True)
        trainable = [p for p in self.net.parameters() if p.requires_grad]
        self.net.train()
        return _RunState(model, opt, sched, scaler, loader, provider, trainable, step, log, bar)

    def _train_step(self, state: _RunState, batch: dict) -> dict[str, torch.Tensor]:
        """One optimizer step on ``batch``; returns its loss terms and ``grad_norm`` (before clipping)."""
        cfg = self.cfg
        terms = self._losses(state.model, state.provider, batch)
        state.opt.zero_grad(set_to_none=True)
        if state.scaler is not None:
            state.scaler.scale(terms["loss"]).backward()
            state.scaler.unscale_(state.opt)
        else:
            terms["loss"].backward()
        clip = cfg.optim.grad_clip if cfg.optim.grad_clip > 0 else float("inf")
        gnorm = torch.nn.utils.clip_grad_norm_(state.trainable, clip)
        if state.scaler is not None:
            state.scaler.step(state.opt)
            state.scaler.update()
        else:
            state.opt.step()
        state.sched.step()
        state.step += 1
        state.pairs += cfg.data.batch_size * self.info.size
        return {**terms, "grad_norm": gnorm}

    def _log(self, state: _RunState, stats: dict[str, torch.Tensor]) -> None:
        """Every ``log_every`` steps and at the last: one ``metrics.csv`` row (terms averaged over ranks)."""
        cfg, step = self.cfg, state.step
        if step % cfg.log_every == 0 or step == cfg.optim.steps:
            now = time.perf_counter()
            row = {"step": step, "lr": state.sched.get_last_lr()[0], "grad_norm": float(stats["grad_norm"])}
            for k in LOGGED:  # terms of the last step (None = its batch kind has no such term)
                row[k] = float(all_reduce_mean(stats[k].detach().float(), self.info)) if k in stats else None
            row["step_time"] = (now - state.t_last) * cfg.data.batch_size * self.info.size / max(state.pairs, 1)
            row["pairs_per_s"] = state.pairs / max(now - state.t_last, 1e-9)
            state.t_last, state.pairs = now, 0
            if state.log is not None:
                state.log.log(row)
            if state.bar is not None:
                state.bar.set_postfix(loss=f"{row['loss']:.4f}", pairs_s=f"{row['pairs_per_s']:.2f}")
        if state.bar is not None:
            state.bar.update(1)

    def _stop_requested(self) -> bool:
        """Whether any rank got SIGTERM / SIGINT (the same answer on every rank)."""
        return any_rank(self._stop, self.info)

    # ------------------------------------------------------------------ files
    def _checkpoint_due(self, step: int) -> bool:
        """Every ``checkpoint_every`` steps and at the last (a signal forces one too, in :meth:`run`)."""
        return step % self.cfg.checkpoint_every == 0 or step == self.cfg.optim.steps

    def _save_checkpoint(self, state: _RunState) -> None:
        """The full resumable state to ``<out_dir>/last.pt`` (rank 0 writes; every rank waits for it)."""
        if self.info.is_main:
            save_checkpoint(self.out_dir / CKPT_NAME, self.net, state.opt, state.sched, state.step,
                            data_position=state.step)
        barrier(self.info)

    def _save_snapshot(self, step: int) -> None:
        """Every ``snapshot_every`` steps (0: never), the weights to ``snapshots/step_NNNNNN.safetensors``."""
        cfg = self.cfg
        if self.info.is_main and cfg.snapshot_every > 0 and step % cfg.snapshot_every == 0:
            save_trained_weights(self.net, cfg, step, self.out_dir / "snapshots" / f"step_{step:06d}.safetensors")

    def _save_final_weights(self, step: int) -> None:
        """The trained weights to ``<out_dir>/model.safetensors`` (rank 0)."""
        if self.info.is_main:
            save_trained_weights(self.net, self.cfg, step, self.out_dir / "model.safetensors")


@dataclass
class _RunState:
    """What one call of :meth:`Trainer.run` works with; ``step`` counts the optimizer steps done."""

    model: nn.Module  # the net, in DistributedDataParallel under torchrun
    opt: torch.optim.Optimizer
    sched: torch.optim.lr_scheduler.LambdaLR
    scaler: Optional[torch.amp.GradScaler]  # fp16 only
    loader: DataLoader
    provider: SemanticProvider
    trainable: list[nn.Parameter]
    step: int
    log: Optional[MetricsLog] = None  # rank 0
    bar: Optional[Any] = None  # tqdm progress bar: rank 0 with cfg.progress
    t_last: float = field(default_factory=time.perf_counter)  # when the last row was logged
    pairs: int = 0  # training pairs (all ranks) since then

    def close(self) -> None:
        """Close the progress bar and the log (its TensorBoard writer)."""
        if self.bar is not None:
            self.bar.close()
        if self.log is not None:
            self.log.close()
