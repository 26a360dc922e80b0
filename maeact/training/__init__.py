"""Training on ``torchrl.trainers.Trainer``: a dataset feed for its collector, our stepper, hooks and DDP.

``loop`` assembles a run from a recipe; ``feed`` is the collector stand-in; ``stepper`` the optimiser step;
``hooks`` logging, validation, checkpoints and progress; ``dist`` multi-process data parallelism.
"""

from maeact.training.dist import DistContext
from maeact.training.feed import DatasetFeed
from maeact.training.loop import TrainingRun, assemble, derive_seed, run_folder, total_steps, train
from maeact.training.resume import RunFolderError
from maeact.training.stepper import TrainStepper, build_optimizer

__all__ = [
    "DatasetFeed",
    "DistContext",
    "RunFolderError",
    "TrainStepper",
    "TrainingRun",
    "assemble",
    "build_optimizer",
    "derive_seed",
    "run_folder",
    "total_steps",
    "train",
]
