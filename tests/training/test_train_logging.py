"""Training loggers: wandb offline beside the CSV metrics, read back from the offline run's own files."""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator
from pathlib import Path

from maeact.config import load_recipe
from tests.conftest import TINY_MODEL


def test_wandb_offline_logging(tiny_dataset_root, tmp_path):
    from maeact.training import train

    recipe = load_recipe(None, [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}",
                                "model.observation=state", *TINY_MODEL, "train.steps=2", "train.val_every=2",
                                "train.device=cpu", "train.log_every=1", "logger=wandb",
                                f"out={tmp_path / 'run'}"])  # fmt: skip
    run = train(recipe, progress=False)
    offline = list((run / "wandb").glob("offline-run-*"))
    assert len(offline) == 1 and list(offline[0].glob("*.wandb"))
    assert (run / "metrics" / "scalars" / "train").is_dir()  # CSV is always written too


def _wandb_records(path: Path) -> Iterator:
    """The protobuf records of an offline ``run-<id>.wandb`` file, read as wandb writes it: a 7-byte header
    (``:W&B``, magic, version), then LevelDB-log records in 32 KiB blocks (crc, length, type: full / first /
    middle / last)."""
    from wandb.proto import wandb_internal_pb2 as pb

    data = path.read_bytes()
    assert data[:4] == b":W&B"
    pos, pending = 7, b""
    while pos + 7 <= len(data):
        if 32768 - pos % 32768 < 7:  # a block's tail too short for a header is padding
            pos += 32768 - pos % 32768
            continue
        _, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        payload, pos = data[pos + 7 : pos + 7 + length], pos + 7 + length
        pending = payload if kind in (1, 2) else pending + payload
        if kind in (1, 4):
            record = pb.Record()
            record.ParseFromString(pending)
            yield record


def test_wandb_gets_the_selection_curves_and_a_rollout_video(tiny_dataset_root, tmp_path):
    """An image policy with selection rollouts and logger=wandb: the offline run's own file holds
    eval/success_<task> for both tasks at each selection step and one video per selection point (its GIF in the
    run's media: both tasks' first episodes side by side); the Rerun recording holds their frames too."""
    from PIL import Image

    from maeact.recording.run_layout import RunLayout
    from maeact.training import train

    steps = 8
    recipe = load_recipe(None, [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}",
                                "data.tasks=[transfer_cube,insertion]", "model.observation=images", *TINY_MODEL,
                                "model.queries=positional", "model.heads=shared", "loss.latent=false",
                                "train.steps=4", "train.eval_every=2", "train.eval_episodes=2",
                                f"train.eval_max_steps={steps}", "train.val_every=2", "train.device=cpu",
                                "logger=wandb", f"out={tmp_path / 'run'}"])  # fmt: skip
    run = train(recipe, progress=False)
    (offline,) = (run / "wandb").glob("offline-run-*")
    rows = []
    for record in _wandb_records(next(offline.glob("run-*.wandb"))):
        if record.WhichOneof("record_type") == "history":
            rows.append({item.key or "/".join(item.nested_key): json.loads(item.value_json)
                         for item in record.history.item})  # fmt: skip
    for task in ("transfer_cube", "insertion"):
        curve = [(r["eval/step"], r[f"eval/success_{task}"]) for r in rows if f"eval/success_{task}" in r]
        assert [s for s, _ in curve] == [2, 4] and all(0.0 <= v <= 1.0 for _, v in curve)
    videos = [r for r in rows if "eval/rollout_video/path" in r]
    assert [(r["eval/step"], r["eval/rollout_video/_type"]) for r in videos] == [(2, "video-file"), (4, "video-file")]
    for r in videos:
        gif = Image.open(offline / "files" / r["eval/rollout_video/path"])
        assert gif.n_frames == steps // 2 and gif.size == (2 * 32, 24)  # every 2nd frame; two 24x32 tasks
    assert (run / "eval" / "step_4" / "rollouts.gif").is_file()
    layout = RunLayout.read(run / "rollouts.rrd")
    assert layout.cameras == ["top"] and layout.steps == [2, 4]
