"""maeact.diagnose's probes on states, gradients and episodes whose answer is known (the harness and the CLI:
tests/diagnose/test_diagnose.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from maeact.checkpoint import save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.diagnose import closest_approach, grad_cosine, insertion_endpoint, phase_error, start_ambiguity
from maeact.diagnose.prototype_beliefs import belief_runs
from maeact.diagnose.prototype_demos import demo_accuracy
from maeact.envs.rewards import RIGHT_FINGER
from maeact.envs.sim import Sim
from maeact.envs.tasks import TASKS, get_task
from maeact.evaluation import evaluate
from maeact.evaluation.rollout import start_objects
from maeact.modules import build_policy
from maeact.training.stepper import mean_pairwise_cosine
from tests.conftest import TINY_MODEL


# -- closest_approach ----------------------------------------------------------------------------------------
def _cube_at(sim: Sim, offset_from_finger: np.ndarray) -> None:
    """Put the red cube's centre at the right finger geom's centre plus ``offset_from_finger`` (m)."""
    m, d = sim.physics.model, sim.physics.data
    adr = int(m.jnt_qposadr[m.name2id("red_box_joint", "joint")])
    d.qpos[adr : adr + 3] = d.geom_xpos[m.name2id(RIGHT_FINGER, "geom")] + offset_from_finger
    sim.physics.forward()


def test_gripper_gaps_is_the_surface_distance_with_the_finger_above_the_object():
    task = get_task("transfer_cube")
    sim = Sim(task)
    sim.reset(task.sample_objects(np.random.default_rng(0)))
    pairs = closest_approach.geom_pairs(sim.physics.model, task.objects)
    _cube_at(sim, np.array([0.0, 0.0, -0.10]))  # 10 cm below the finger geom's centre
    gap, dx, dy, dz = closest_approach.gripper_gaps(sim.physics, pairs)["red_box_joint"]["right"]
    assert 0.0 < gap < 0.10 and dz == pytest.approx(gap, abs=0.01) and abs(dx) < 0.01 and abs(dy) < 0.01
    far = closest_approach.gripper_gaps(sim.physics, pairs)["red_box_joint"]["left"][0]
    assert far > 0.2  # the left gripper starts on the other side of the table
    _cube_at(sim, np.zeros(3))  # overlapping the finger: touching or penetrating
    assert closest_approach.gripper_gaps(sim.physics, pairs)["red_box_joint"]["right"][0] <= 0.0


def _approach(stage: int, right_cm: float, dz: float) -> dict:
    far = {"cm": 30.0, "step": 0, "offset_cm": [0.0, 0.0, 30.0]}
    near = {"cm": right_cm, "step": 120, "offset_cm": [0.0, 0.0, dz]}
    return {"stage": stage, "success": stage == 4, "closest": {"red_box_joint": {"left": far, "right": near}}}


def test_closest_approach_summary_names_the_nearest_gripper_with_medians_and_the_stage_1_count():
    s = closest_approach.summary([_approach(0, 8.0, 7.5), _approach(0, 9.0, 8.5), _approach(4, 0.0, 0.0)])
    assert (s["episodes"], s["stage_1"], s["success"]) == (3, 1, 1)
    assert s["objects"]["red_box_joint"] == {"gripper": "right", "median_cm": 8.0, "median_dz_cm": 7.5}
    row = closest_approach.table_row("ckpt", "transfer_cube", s)
    assert row == "| ckpt | transfer_cube | 1/3 | 1/3 | red_box: right 8.0 (+7.5) |"


# -- insertion_endpoint --------------------------------------------------------------------------------------
def test_peg_in_socket_gives_the_gap_to_the_pin_the_lateral_offset_and_the_tilt():
    task = get_task("insertion")
    sim = Sim(task)
    sim.reset(task.sample_objects(np.random.default_rng(0)))
    physics = sim.physics
    m, d = physics.model, physics.data
    peg, pin = m.name2id("red_peg", "geom"), m.name2id("pin", "geom")
    adr = int(m.jnt_qposadr[m.name2id("red_peg_joint", "joint")])
    touching = m.geom_size[peg][0] + m.geom_size[pin][0]  # centre distance of end faces in contact
    target = d.geom_xpos[pin] + np.array([touching + 0.01, 0.003, 0.004])  # 1 cm short, 5 mm off the axis
    d.qpos[adr : adr + 3] += target - d.geom_xpos[peg]
    physics.forward()
    gap, lateral, angle = insertion_endpoint.peg_in_socket(physics)
    assert gap == pytest.approx(0.01, abs=1e-6) and lateral == pytest.approx(0.005, abs=1e-6)
    assert angle == pytest.approx(0.0, abs=1e-4)
    half = np.radians(10.0) / 2  # turn the peg 10 deg about the vertical
    d.qpos[adr + 3 : adr + 7] = (np.cos(half), 0.0, 0.0, np.sin(half))
    physics.forward()
    assert insertion_endpoint.peg_in_socket(physics)[2] == pytest.approx(10.0, abs=1e-3)


def _insertion(success: bool, gap_at_contact: float | None, lateral_at_contact: float | None) -> dict:
    return {"success": success, "gap_cm_at_contact": gap_at_contact, "lateral_mm_at_contact": lateral_at_contact,
            "step_at_contact": None if gap_at_contact is None else 300, "angle_deg_at_contact": 1.0,
            "closest_gap_cm": 0.0 if success else 1.9, "lateral_mm_at_closest": 9.0 if success else 5.0,
            "angle_deg_at_closest": 2.0}  # fmt: skip


def test_insertion_summary_splits_clean_entries_from_rim_hits():
    episodes = [_insertion(True, 0.0, 10.0), _insertion(True, 2.1, 16.0), _insertion(False, 2.1, 17.0),
                _insertion(False, 2.0, 15.0), _insertion(False, None, None)]  # fmt: skip
    s = insertion_endpoint.summary(episodes)
    assert (s["success"], s["failed"], s["no_contact"]) == (2, 3, 1)
    assert (s["clean_entry_success"], s["clean_entry"], s["rim_first_success"], s["rim_first"]) == (1, 1, 1, 3)
    assert s["failed_median_lateral_mm_at_contact"] == pytest.approx(16.0)  # the failure without contact has none
    assert s["failed_off_axis_8mm"] == 0
    row = insertion_endpoint.table_row("ckpt", s)
    assert row.startswith("| ckpt | 2/5 | 1/1 | 1/3 | 1 | 1.9 / 5.0 / 2.0 |")


# -- phase_error ---------------------------------------------------------------------------------------------
def test_horizon_error_is_split_by_chunk_position_and_masks_padding():
    steps, chunk, joints = 3, 4, 14
    target = torch.zeros(steps, chunk, joints)
    pred = torch.arange(chunk, dtype=torch.float32).view(1, chunk, 1).expand(steps, chunk, joints).clone()
    valid = torch.ones(steps, chunk)
    valid[2, 3] = 0  # a padded position (past the episode's end) does not count
    pred[2, 3] = 100.0
    sums, counts = phase_error.horizon_l1(pred, target, valid, spans=2)
    np.testing.assert_allclose(counts, [6, 5])
    np.testing.assert_allclose(sums / counts, [0.5, 2.4])  # positions 0-1: (0 + 1) / 2; 2-3: (3 * 2 + 2 * 3) / 5


def test_first_chunk_trace_is_the_mean_over_episodes_and_tabled_at_span_ends():
    chunks = [torch.zeros(4, 2), torch.ones(4, 2) * 2]
    chunks[1][3, 1] = 4.0
    trace = phase_error.mean_trace(chunks)
    assert trace == [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 2.0]]
    rows = {"a.pt": {"first_chunk_mean_pred": trace, "first_chunk_mean_demo": phase_error.mean_trace(chunks[:1])}}
    lines = phase_error.trace("t", rows, [6, 13], spans=2)
    assert lines[2] == "| checkpoint | joint | step 1 | step 3 |"
    assert lines[4] == "| a.pt | 6 | 1.00 / 0.00 | 1.00 / 0.00 |"
    assert lines[5] == "| a.pt | 13 | 1.00 / 0.00 | 2.00 / 0.00 |"


# -- grad_cosine ---------------------------------------------------------------------------------------------
def test_alignment_says_which_task_the_others_oppose_and_which_the_sum_serves():
    grads = [torch.tensor([1.0, 0.0]), torch.tensor([0.0, 2.0]), torch.tensor([-1.0, 0.0])]
    out = grad_cosine.alignment(grads)
    torch.testing.assert_close(out["pairwise"], torch.tensor([[1.0, 0.0, -1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 1.0]]))
    torch.testing.assert_close(out["grad_norm"], torch.tensor([1.0, 2.0, 1.0]))
    # task 0's others sum to (-1, 2) and task 2's to (1, 2): both opposed; task 1's to (0, 0), read as 0
    torch.testing.assert_close(out["cosine_with_others"], torch.tensor([-1 / math.sqrt(5), 0.0, -1 / math.sqrt(5)]))
    # the sum (0, 2) is task 1's direction and orthogonal to the two that cancel
    torch.testing.assert_close(out["cosine_with_sum"], torch.tensor([0.0, 1.0, 0.0]))
    assert mean_pairwise_cosine(grads) == out["pairwise"].triu(1).sum() / 3


# -- prototype_demos / prototype_beliefs ---------------------------------------------------------------------
def _ckpt(root, tmp, extra: list[str]):
    recipe = load_recipe(None, ["name=tiny", f"data.root={root}", f"data.cache_dir={tmp / 'cache'}",
                                "data.tasks=[transfer_cube,insertion]", "model.observation=state", *TINY_MODEL,
                                *extra])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    torch.manual_seed(0)
    return save_checkpoint(tmp / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor,
                           step=0)  # fmt: skip


@pytest.fixture(scope="module")
def mae_ckpt(tiny_dataset_root, tmp_path_factory):
    """A real (untrained) state-only MAE-ACT checkpoint with statistics from real episodes."""
    return _ckpt(tiny_dataset_root, tmp_path_factory.mktemp("mae"), ["model.queries=mixture", "model.heads=task"])


def test_demo_accuracy_is_per_task_for_both_latents_and_repeatable(mae_ckpt):
    first = demo_accuracy(str(mae_ckpt), batches=2, batch_size=8)
    assert first == demo_accuracy(str(mae_ckpt), batches=2, batch_size=8)  # the same batches and z
    assert set(first["samples_per_task"]) == {"transfer_cube", "insertion"}
    assert all(n > 0 for n in first["samples_per_task"].values())
    for mode in ("posterior_z", "z0"):
        assert set(first[mode]) == {"transfer_cube", "insertion"}
        assert all(0.0 <= acc <= 1.0 for acc in first[mode].values())


def test_demo_accuracy_refuses_a_policy_without_a_prototype(tiny_dataset_root, tmp_path):
    ckpt = _ckpt(tiny_dataset_root, tmp_path, [])
    with pytest.raises(ValueError, match="has no task prototype"):
        demo_accuracy(str(ckpt), batches=1)


def test_belief_runs_cover_every_recorded_step(mae_ckpt, tmp_path):
    report = evaluate(mae_ckpt, tasks=["insertion"], episodes=2, seeds=1, max_steps=9, record=2,
                      temporal_ensemble="on", out=tmp_path, progress=False)  # fmt: skip
    result = belief_runs(report["recording"])
    assert set(result["episodes"]) == {"0", "1"}
    for episode in result["episodes"].values():
        runs = episode["runs"]
        assert runs[0][1] == 0 and runs[-1][2] == 8  # from the first step to the last
        assert all(a[2] + 1 == b[1] and a[0] != b[0] for a, b in itertools.pairwise(runs))  # contiguous
        assert sum(episode["step0"].values()) == pytest.approx(1.0, abs=1e-2)


# -- start_ambiguity -----------------------------------------------------------------------------------------
SIX = ["insertion", "transfer_cube", "transfer_cube_mirror", "insertion_mirror", "stack_cube", "cube_to_bin"]


def test_twins_are_the_tasks_with_the_same_objects():
    assert set(SIX) <= set(TASKS)
    twins = start_ambiguity.twins(SIX)
    assert twins["transfer_cube"] == ["transfer_cube_mirror"] and twins["insertion_mirror"] == ["insertion"]
    assert twins["stack_cube"] == [] and twins["cube_to_bin"] == []  # a second object of their own


def _episode(task: str, seed: int, episode: int, beliefs: list[int] | None, stage: int) -> dict:
    ep = {"task": task, "seed": seed, "episode": episode, "temporal_ensemble": True, "max_reward": stage}
    return ep | ({"beliefs": beliefs} if beliefs is not None else {})


def _report(episodes: list[dict]) -> dict:
    return {"recipe": {"data": {"tasks": SIX}}, "episodes": episodes}


def test_the_distance_to_the_mirror_is_the_cubes_distance_from_the_centre_line():
    # the mirror's cube x is in [-0.2, 0] with the same y range, so its nearest start is the cube moved to x = 0
    episodes = [_episode("transfer_cube", 100000, i, [0, 400, 0, 0, 0, 0], 4) for i in range(5)]
    result = start_ambiguity.analyse(_report(episodes), samples=20000)
    for ep in result["transfer_cube"]["transfer_cube_mirror"]:
        x = start_objects("transfer_cube", ep["seed"], ep["episode"])[0]
        assert ep["gap_cm"] == pytest.approx(100 * x, abs=0.3)
        assert ep["twin_share"] == 0.0 and ep["success"]


def test_the_table_bins_episodes_by_distance_with_the_twin_belief():
    near = next(i for i in range(1000) if start_objects("transfer_cube", 100000, i)[0] < 0.008)
    far = next(i for i in range(1000) if start_objects("transfer_cube", 100000, i)[0] > 0.1)
    episodes = [
        _episode("transfer_cube", 100000, near, [0, 100, 300, 0, 0, 0], 0),  # believed the mirror 3/4 of the steps
        _episode("transfer_cube", 100000, far, [0, 400, 0, 0, 0, 0], 4),
        _episode("insertion", 100000, 0, [390, 0, 0, 10, 0, 0], 4),  # its twin's starts are far from every one
        _episode("stack_cube", 100000, 0, [0, 0, 0, 0, 400, 0], 4),  # no twin: not in the table
    ]
    result = start_ambiguity.analyse(_report(episodes), samples=5000)
    assert set(result) == {"transfer_cube", "insertion"}  # the tasks with episodes in the report and a twin ...
    assert result["insertion"]["insertion_mirror"][0]["gap_cm"] > 20  # peg and socket start 20+ cm from the twin's
    rows = start_ambiguity.table_rows("r", result)
    assert "| r | transfer_cube | transfer_cube_mirror | 0-1 cm | 1 | 0.750 | 1 | 0.00 |" in rows
    assert "| r | transfer_cube | transfer_cube_mirror | >= 5 cm | 1 | 0.000 | 0 | 1.00 |" in rows
    assert "| r | insertion | insertion_mirror | >= 5 cm | 1 | 0.025 | 0 | 1.00 |" in rows


def test_a_policy_without_a_prototype_gets_success_by_distance_alone():
    result = start_ambiguity.analyse(_report([_episode("transfer_cube", 100000, 0, None, 4)]), samples=1000)
    (row,) = start_ambiguity.table_rows("u", result)
    assert row.endswith("| 1 | - | - | 1.00 |")
    assert np.isfinite(result["transfer_cube"]["transfer_cube_mirror"][0]["gap_cm"])


def test_also_measures_a_separate_policys_distance_to_a_twin_it_never_saw():
    report = {"recipe": {"data": {"tasks": ["transfer_cube_mirror"]}},
              "episodes": [_episode("transfer_cube_mirror", 100000, 0, None, 4)]}  # fmt: skip
    assert start_ambiguity.analyse(report, samples=1000) == {}  # alone, the task has no twin
    also = start_ambiguity.analyse(report, samples=1000, also=("transfer_cube",))
    (ep,) = also["transfer_cube_mirror"]["transfer_cube"]
    x = start_objects("transfer_cube_mirror", 100000, 0)[0]
    assert ep["twin_share"] is None and ep["gap_cm"] == pytest.approx(-100 * x, abs=1.0)
