"""The simulated ALOHA world: task registry, joint-position TorchRL env, end-effector sim, scripted demos."""

from maeact.envs.tasks import TASKS, TaskSpec, get_task

__all__ = ["TASKS", "TaskSpec", "get_task"]
