"""The floor under the state-only mini's training step: the same shapes in plain PyTorch, beside the framework.

    .venv/bin/python -m bench.floor                 # fp32 and bf16 autocast, 30 timed steps each
    .venv/bin/python -m bench.floor --steps 100 --data-root data

The plain model is what a hand-written script would train: `nn.TransformerEncoder` / `nn.TransformerDecoder`
layers (post-norm, ReLU, dropout 0.1) at the mini's sizes (D 128, FF 512, 8 heads, 2 CVAE + 2 encoder layers,
1 decoder layer, chunk 100, latent 32, batch 8), the same tokens (CVAE: [CLS, qpos, 100 actions]; encoder:
[latent, qpos, object state]; decoder: 100 learned queries), L1 + 10 KL, AdamW. The framework's step is the
real one: `maeact train`'s assembled run for ``mini/act_separate_transfer_cube`` (TensorDict modules, loss
modules, the trainer's stepper), timed step by step as in `bench/train.py` (the batch drawn outside the timer).
Prints both and their ratio; the framework's target is within 1.05x of the floor.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch
from torch import nn

import maeact  # noqa: F401  (before tensordict: preloads triton ahead of EGL)
from bench.train import D128, Case, run_case

D, FF, HEADS, CVAE_LAYERS, ENC_LAYERS, DEC_LAYERS, CHUNK, LATENT, BATCH, JOINTS, OBJECT = (
    128, 512, 8, 2, 2, 1, 100, 32, 8, 14, 7)  # fmt: skip


class PlainACT(nn.Module):
    """ACT's state-only CVAE in stock PyTorch layers (positions added once at the input, as a plain script would)."""

    def __init__(self) -> None:
        super().__init__()

        def encoder(layers: int) -> nn.TransformerEncoder:
            layer = nn.TransformerEncoderLayer(D, HEADS, FF, dropout=0.1, batch_first=True)
            return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)

        self.cvae = encoder(CVAE_LAYERS)
        self.encoder = encoder(ENC_LAYERS)
        decoder_layer = nn.TransformerDecoderLayer(D, HEADS, FF, dropout=0.1, batch_first=True)
        self.decoder = nn.TransformerDecoder(decoder_layer, DEC_LAYERS)
        self.cls = nn.Parameter(torch.zeros(1, 1, D))
        self.cvae_pos = nn.Parameter(torch.zeros(1, CHUNK + 2, D))
        self.enc_pos = nn.Parameter(torch.zeros(1, 3, D))
        self.queries = nn.Parameter(torch.zeros(1, CHUNK, D))
        self.action_in, self.qpos_in = nn.Linear(JOINTS, D), nn.Linear(JOINTS, D)
        self.qpos_enc, self.object_in = nn.Linear(JOINTS, D), nn.Linear(OBJECT, D)
        self.to_latent, self.latent_in = nn.Linear(D, 2 * LATENT), nn.Linear(LATENT, D)
        self.head = nn.Linear(D, JOINTS)

    def forward(self, qpos, objects, actions):
        b = qpos.shape[0]
        x = torch.cat([self.cls.expand(b, -1, -1), self.qpos_in(qpos)[:, None], self.action_in(actions)], 1)
        mu, logvar = self.to_latent(self.cvae(x + self.cvae_pos)[:, 0]).chunk(2, -1)
        z = mu + (0.5 * logvar).exp() * torch.randn_like(mu)
        tokens = torch.stack([self.latent_in(z), self.qpos_enc(qpos), self.object_in(objects)], 1)
        memory = self.encoder(tokens + self.enc_pos)
        out = self.decoder(self.queries.expand(b, -1, -1), memory)
        return self.head(out), mu, logvar


def plain_step_time(steps: int, warmup: int, amp: bool) -> float:
    torch.manual_seed(0)
    model = PlainACT().train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=1e-4)
    qpos, objects = torch.randn(BATCH, JOINTS), torch.randn(BATCH, OBJECT)
    actions, valid = torch.randn(BATCH, CHUNK, JOINTS), torch.ones(BATCH, CHUNK, 1)
    times = []
    for i in range(warmup + steps):
        start = time.perf_counter()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp):
            pred, mu, logvar = model(qpos, objects, actions)
            l1 = ((pred.float() - actions).abs() * valid).mean()
            kl = (-0.5 * (1 + logvar.float() - mu.float().square() - logvar.float().exp())).sum(-1).mean()
        optimizer.zero_grad(set_to_none=True)
        (l1 + 10 * kl).backward()
        optimizer.step()
        if i >= warmup:
            times.append(time.perf_counter() - start)
    return statistics.median(times)


def framework_step_time(steps: int, warmup: int, amp: bool, data_root: Path) -> float | None:
    args = argparse.Namespace(data_root=data_root, episodes=2, warmup=warmup, device="cpu", threads=1)
    case = Case("framework", "mini/act_separate_transfer_cube", steps, (*D128, f"train.amp={str(amp).lower()}"))
    with tempfile.TemporaryDirectory(prefix="maeact-floor-") as cache:
        timing = run_case(case, args, Path(cache))
    return statistics.median(timing.step_s) if timing is not None else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--data-root", type=Path, default=Path("data"), help="holds sim_transfer_cube_scripted")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"state-only mini (D {D}, FF {FF}, C {CHUNK}, batch {BATCH}), 1 torch thread, median of {args.steps} "
          f"steps after {args.warmup} warm-up, torch {torch.__version__}")  # fmt: skip
    print("| precision | plain PyTorch (ms) | maeact through the trainer (ms) | maeact / plain |")
    print("| --- | --- | --- | --- |")
    for amp in (False, True):
        plain = plain_step_time(args.steps, args.warmup, amp)
        ours = framework_step_time(args.steps, args.warmup, amp, args.data_root)
        ratio = f"{ours / plain:.3f}" if ours is not None else "-"
        ours_ms = f"{1e3 * ours:.1f}" if ours is not None else "- (no dataset)"
        print(f"| {'bf16 autocast' if amp else 'fp32'} | {1e3 * plain:.1f} | {ours_ms} | {ratio} |", flush=True)


if __name__ == "__main__":
    main()
