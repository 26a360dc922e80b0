"""`maeact view`: dataset episodes (an episode folder or one ``.hdf5`` file) -> one Rerun recording."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from maeact.data.hdf5 import Episode, list_episodes, read_episode
from maeact.recording.writer import DEFAULT_JPEG_QUALITY, EpisodeRecorder

log = logging.getLogger(__name__)


def record_dataset_episode(
    path_or_episode: str | Path | Episode,
    out_rrd: str | Path,
    *,
    cameras: Sequence[str] | None = None,
    jpeg_quality: int | None = DEFAULT_JPEG_QUALITY,
) -> Path:
    """Write one demonstration (an ``episode_<i>.hdf5`` file or an `Episode`) to `out_rrd` as ``episode_0``."""
    if isinstance(path_or_episode, Episode):
        episode, source = path_or_episode, {}
    else:
        episode, source = read_episode(path_or_episode, cameras=cameras), {"source": Path(path_or_episode).name}
    with EpisodeRecorder(out_rrd, jpeg_quality=jpeg_quality) as rec:
        rec.log_episode(episode, cameras=cameras, **source)
    return Path(out_rrd)


def run_view(target: Path, out: Path | None, episodes: int | None, cameras: list[str] | None) -> Path:
    """`maeact view`: episodes of a dataset folder (or one ``.hdf5`` file) -> one ``.rrd``; returns its path.

    The default output sits next to the data: ``<folder>/episodes.rrd`` or ``<file>.rrd``.
    """
    target = Path(target)
    files = _episode_files(target)
    if episodes is not None:
        if episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {episodes}")
        files = files[:episodes]
    out = Path(out) if out is not None else (target / "episodes.rrd" if target.is_dir() else target.with_suffix(".rrd"))
    with EpisodeRecorder(out, recording_name=target.name) as rec:
        for path in files:
            rec.log_episode(read_episode(path, cameras=cameras), cameras=cameras, source=path.name)
    log.info("open it with: rerun %s", out)
    return out


def _episode_files(target: Path) -> list[Path]:
    if not target.exists():
        raise FileNotFoundError(
            f"{target} does not exist; pass a dataset folder of episode_<i>.hdf5 files or one such file"
        )
    if target.is_dir():
        files = list_episodes(target)
        if not files:
            raise ValueError(f"{target} holds no episode_<i>.hdf5 files; collect some with `maeact collect`")
        return files
    if target.suffix != ".hdf5":
        raise ValueError(f"{target} is not an episode file (expected .hdf5); pass an episode_<i>.hdf5 or its folder")
    return [target]


def run_recording(run: Path) -> tuple[Path, str | None]:
    """A training run folder's recording and, while the run trains with ``train.rerun=serve``, its live server's
    URL (None otherwise); one-line errors for a folder without a recording."""
    from omegaconf import OmegaConf

    from maeact.data.atomic import lock_held
    from maeact.recording.run_recording import RUN_RECORDING

    path = Path(run) / RUN_RECORDING
    config = Path(run) / "config.yaml"
    train = OmegaConf.load(config).get("train", {}) if config.is_file() else {}
    live = None
    if train.get("rerun") == "serve" and lock_held(Path(run) / ".lock"):
        live = f"rerun+http://127.0.0.1:{train.get('rerun_port', 9876)}/proxy"
    if not path.is_file() and live is None:
        raise FileNotFoundError(
            f"run folder {run} has no {RUN_RECORDING} yet: a run records its selection rollouts there (train.eval_every"
            " > 0 and train.rerun=file or serve, the default) from its first selection rollout on"
        )
    return path, live


def viewer_command(target: str | Path, *, web: bool = False) -> list[str]:
    """The rerun viewer's command line for a file or a gRPC URL (``web``: the web viewer, served on port 9090)."""
    from maeact.recording.segments import rerun_cli

    return [*rerun_cli(), str(target), *(["--web-viewer"] if web else [])]
