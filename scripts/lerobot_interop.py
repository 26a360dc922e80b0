"""Check maeact's LeRobot import/export against LeRobot itself. Runs in a SCRATCH virtualenv holding
``lerobot==0.4.4`` (never this project's venv, never a dependency):

    python3.11 -m venv /tmp/lerobot-venv && /tmp/lerobot-venv/bin/pip install lerobot==0.4.4 h5py
    /tmp/lerobot-venv/bin/python scripts/lerobot_interop.py fixture tests/fixtures/lerobot_v30_transfer_cube
    /tmp/lerobot-venv/bin/python scripts/lerobot_interop.py check <exported folder> <episode folder>

``fixture`` writes a tiny dataset with LeRobot's own writer (`LeRobotDataset.create`, `add_frame`,
`save_episode`, `finalize`) whose values follow a formula, and the formula's constants next to it
(``<folder>.expected.json``), for tests/data/test_lerobot.py to import. ``check`` opens a ``maeact export-lerobot``
folder with LeRobot's `LeRobotDataset` and compares every frame to the source episode files; it prints one line
per episode and a summary, and exits non-zero on a mismatch.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np

LENGTHS = (30, 25)
STATE_SCALE = 0.5
ACTION_OFFSET = 0.25
CHANNEL_OFFSETS = (0, 30, 60)
SIZE = (24, 32)


def make_fixture(root: Path) -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    shutil.rmtree(root, ignore_errors=True)
    names = [f"{side}_{j}" for side in ("left", "right") for j in range(7)]
    features = {
        "observation.state": {"dtype": "float32", "shape": (14,), "names": names},
        "action": {"dtype": "float32", "shape": (14,), "names": names},
        "observation.images.top": {"dtype": "video", "shape": (*SIZE, 3), "names": ["height", "width", "channels"]},
    }
    ds = LeRobotDataset.create("maeact/fixture", fps=50, features=features, root=root, robot_type="aloha")
    for i, n in enumerate(LENGTHS):
        for k in range(n):
            state = (STATE_SCALE * (i + 1) * np.sin(k / 10 + np.arange(14))).astype(np.float32)
            colour = np.clip(k * 5 + i * 40 + np.array(CHANNEL_OFFSETS), 0, 255).astype(np.uint8)
            frame = np.broadcast_to(colour, (*SIZE, 3)).copy()
            ds.add_frame({"observation.state": state, "action": state + np.float32(ACTION_OFFSET),
                          "observation.images.top": frame, "task": "transfer_cube"})  # fmt: skip
        ds.save_episode()
    ds.finalize()
    expected = {"lengths": list(LENGTHS), "state_scale": STATE_SCALE, "action_offset": ACTION_OFFSET,
                "channel_offsets": list(CHANNEL_OFFSETS), "written_by": "lerobot 0.4.4 LeRobotDataset"}  # fmt: skip
    root.with_name(root.name + ".expected.json").write_text(json.dumps(expected, indent=2) + "\n")
    print(f"fixture: {root} ({len(LENGTHS)} episodes, {sum(LENGTHS)} frames)")


def check_export(exported: Path, episodes: Path) -> int:
    import h5py
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("maeact/export", root=exported, video_backend="pyav")
    print(f"LeRobotDataset opened {exported}: {ds.num_episodes} episodes, {ds.num_frames} frames, fps {ds.fps}, "
          f"cameras {ds.meta.camera_keys}")  # fmt: skip
    bad = 0
    for ep_index in range(ds.num_episodes):
        with h5py.File(episodes / f"episode_{ep_index}.hdf5", "r") as f:
            qpos, action = f["observations/qpos"][()], f["action"][()]
            images = {c: f[f"observations/images/{c}"][()] for c in f["observations/images"]}
        start = int(ds.meta.episodes[ep_index]["dataset_from_index"])
        state_err = action_err = image_err = 0.0
        for k in range(len(qpos)):
            item = ds[start + k]
            assert int(item["episode_index"]) == ep_index and int(item["frame_index"]) == k
            state_err = max(state_err, float(np.abs(item["observation.state"].numpy() - qpos[k]).max()))
            action_err = max(action_err, float(np.abs(item["action"].numpy() - action[k]).max()))
            for cam, frames in images.items():
                decoded = (item[f"observation.images.{cam}"].numpy().transpose(1, 2, 0) * 255).round()
                image_err = max(image_err, float(np.abs(decoded - frames[k]).mean()))
        ok = state_err == 0 and action_err == 0 and image_err < 3.0
        bad += not ok
        print(f"episode {ep_index}: {len(qpos)} frames, task {item['task']!r}, max |state| err {state_err:g}, "
              f"max |action| err {action_err:g}, worst frame mean |pixel| err {image_err:.2f}/255 "
              f"{'ok' if ok else 'MISMATCH'}")  # fmt: skip
    print(f"{ds.num_episodes - bad}/{ds.num_episodes} episodes match")
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["fixture"] and len(sys.argv) == 3:
        make_fixture(Path(sys.argv[2]).resolve())
    elif sys.argv[1:2] == ["check"] and len(sys.argv) == 4:
        sys.exit(check_export(Path(sys.argv[2]).resolve(), Path(sys.argv[3]).resolve()))
    else:
        sys.exit(__doc__)
