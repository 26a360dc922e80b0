"""Evaluator: protocol figures, determinism across workers, eval.json, the table, and the rollout recording."""

from __future__ import annotations

import dataclasses
import json

import matplotlib.image
import pytest
import torch

from maeact.checkpoint import save_checkpoint
from maeact.config import load_recipe
from maeact.data.dataset import TaskDatasets
from maeact.evaluation import EVAL_SEED_BASE, EvaluationStopped, evaluate, record_episode, results_table
from maeact.evaluation.progress import journal_progress
from maeact.modules import build_policy
from maeact.recording import Recording
from tests.conftest import TINY_MODEL
from tests.scripts import fresh_python


@pytest.fixture(scope="module")
def untrained_ckpt(tiny_dataset_root, tmp_path_factory):
    """A real (untrained) MAE-ACT state-only checkpoint with statistics from real episodes."""
    tmp = tmp_path_factory.mktemp("ckpt")
    recipe = load_recipe(None, ["name=tiny", f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp / 'cache'}",
                                "data.tasks=[transfer_cube,insertion]", "model.observation=state",
                                "model.queries=mixture", "model.heads=task", *TINY_MODEL])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    torch.manual_seed(0)
    return save_checkpoint(
        tmp / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0
    )


def test_eval_report_and_determinism_across_workers(untrained_ckpt, tmp_path):
    kwargs = {"episodes": 2, "seeds": 2, "max_steps": 12, "progress": False}
    one = evaluate(untrained_ckpt, workers=1, out=tmp_path / "w1", **kwargs)

    # Two workers, stopped once an episode is in (as a training run's stop signal stops its selection rollout),
    # then rerun: the journalled episodes are kept, the rest run, the report is the one-worker run's.
    def one_episode_in() -> bool:
        progress = journal_progress(tmp_path / "w2")
        return progress is not None and progress.done >= 1

    with pytest.raises(EvaluationStopped) as cut:
        evaluate(untrained_ckpt, workers=2, out=tmp_path / "w2", stop=one_episode_in, **kwargs)
    assert 1 <= cut.value.done < cut.value.total == 16 and not (tmp_path / "w2" / "eval.json").exists()
    two = evaluate(untrained_ckpt, workers=2, out=tmp_path / "w2", **kwargs)
    assert two["resumed_episodes"] == cut.value.done
    digests = [(e["task"], e["seed"], e["episode"], e["temporal_ensemble"], e["digest"]) for e in one["episodes"]]
    assert digests == [
        (e["task"], e["seed"], e["episode"], e["temporal_ensemble"], e["digest"]) for e in two["episodes"]
    ]
    assert len(one["episodes"]) == 2 * 2 * 2 * 2  # tasks x modes x seeds x episodes
    assert {e["seed"] for e in one["episodes"]} == {EVAL_SEED_BASE, 2 * EVAL_SEED_BASE}
    # The two modes run the same start poses but act differently.
    te = {(e["task"], e["seed"], e["episode"]): e["digest"] for e in one["episodes"] if e["temporal_ensemble"]}
    chunk = {(e["task"], e["seed"], e["episode"]): e["digest"] for e in one["episodes"] if not e["temporal_ensemble"]}
    assert te.keys() == chunk.keys() and te != chunk
    saved = json.loads((tmp_path / "w1" / "eval.json").read_text())
    assert saved["checkpoint_sha256"] == one["checkpoint_sha256"] and saved["maeact_version"]
    cube = saved["summary"]["transfer_cube"]["te"]
    assert cube["episodes"] == 4 and len(cube["success"]["per_seed"]) == 2
    assert 0.0 <= cube["task_accuracy"]["mean"] <= 1.0
    table = (tmp_path / "w1" / "table.md").read_text()
    assert table.startswith("| Model | Peg Insertion w/ TE Success") and "| tiny |" in table


def test_eval_reports_the_prototype_confusion_matrix(untrained_ckpt, tmp_path):
    """true x believed task over control steps, per mode: rows sum to the steps run, the diagonal is the
    prototype accuracy, table.md and the heat map show it."""
    from viz.confusion import plot_confusion

    episodes, seeds, steps = 2, 2, 10
    report = evaluate(untrained_ckpt, episodes=episodes, seeds=seeds, max_steps=steps, out=tmp_path, progress=False)
    conf = json.loads((tmp_path / "eval.json").read_text())["confusion"]
    assert conf["unit"] == "control steps" and conf["believed"] == ["transfer_cube", "insertion"]
    for mode in ("te", "no_te"):
        cells = conf[mode]
        assert cells["true"] == ["transfer_cube", "insertion"]
        for i, task in enumerate(cells["true"]):
            assert sum(cells["steps"][i]) == episodes * seeds * steps  # the belief is counted at every step
            assert sum(cells["share"][i]) == pytest.approx(1.0)
            accuracy = report["summary"][task][mode]["task_accuracy"]["mean"]  # equal-length episodes: pooled
            assert cells["share"][i][conf["believed"].index(task)] == pytest.approx(accuracy)
            eps = [e for e in report["episodes"] if e["task"] == task and e["temporal_ensemble"] == (mode == "te")]
            assert [sum(col) for col in zip(*(e["beliefs"] for e in eps), strict=True)] == cells["steps"][i]
    table = (tmp_path / "table.md").read_text()
    assert "Prototype confusion w/ TE" in table and "Prototype confusion w/o TE" in table
    assert "| true / believed | Transfer Cube | Peg Insertion | steps |" in table
    assert table.count(f" | {episodes * seeds * steps} |") == 4  # two rows per mode, each with its step count
    image = matplotlib.image.imread(plot_confusion(report, tmp_path / "confusion.png", dpi=60))
    assert image.shape[0] > 150 and image[..., :3].std() > 0.05


def test_eval_without_a_prototype_has_no_confusion_matrix(tiny_dataset_root, tmp_path):
    overrides = ["name=act", f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'c'}",
                 "data.tasks=[transfer_cube,insertion]", "model.observation=state", *TINY_MODEL]  # fmt: skip
    recipe = load_recipe(None, overrides)
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="state", progress=False)
    ckpt = save_checkpoint(tmp_path / "act.pt", recipe=recipe, policy=build_policy(recipe.model),
                           processor=ds.processor, step=0)  # fmt: skip
    report = evaluate(ckpt, tasks=["insertion"], episodes=1, seeds=1, max_steps=4, temporal_ensemble="on",
                      out=tmp_path / "eval", progress=False)  # fmt: skip
    assert "confusion" not in report and report["episodes"][0]["beliefs"] is None
    assert "Prototype confusion" not in (tmp_path / "eval" / "table.md").read_text()
    with pytest.raises(ValueError, match="routes nothing by the task"):  # nothing for a task oracle to route
        evaluate(ckpt, task_oracle=True, progress=False)


def test_eval_temporal_ensemble_weight_is_a_protocol_option(untrained_ckpt, tmp_path):
    """``ensemble_k`` changes the TE episodes only, is recorded in the protocol and named under the table; ACT's
    default leaves the table as it was."""
    kwargs = {"tasks": ["transfer_cube"], "episodes": 2, "seeds": 1, "max_steps": 12, "progress": False}
    act = evaluate(untrained_ckpt, out=tmp_path / "act", **kwargs)
    newest = evaluate(untrained_ckpt, ensemble_k=-0.5, out=tmp_path / "newest", **kwargs)
    assert act["protocol"]["temporal_ensemble_k"] == 0.01 and newest["protocol"]["temporal_ensemble_k"] == -0.5

    def digests(report, te):
        return [e["digest"] for e in report["episodes"] if e["temporal_ensemble"] == te]

    assert digests(act, False) == digests(newest, False) and digests(act, True) != digests(newest, True)
    assert "k = -0.5 (ACT's 0.01)" in (tmp_path / "newest" / "table.md").read_text()
    assert "k = " not in (tmp_path / "act" / "table.md").read_text()


def test_eval_execute_steps_changes_the_chunked_mode_only(untrained_ckpt, tmp_path):
    """Without TE, ``execute_steps`` re-queries every N steps instead of every chunk: recorded in the protocol,
    named under the table, the TE episodes untouched; more than the chunk length is refused."""
    kwargs = {"tasks": ["transfer_cube"], "episodes": 2, "seeds": 1, "max_steps": 12, "progress": False}
    act = evaluate(untrained_ckpt, out=tmp_path / "act", **kwargs)
    short = evaluate(untrained_ckpt, execute_steps=3, out=tmp_path / "short", **kwargs)
    assert act["protocol"]["execute_steps"] == 10 and short["protocol"]["execute_steps"] == 3  # chunk_size 10

    def digests(report, te):
        return [e["digest"] for e in report["episodes"] if e["temporal_ensemble"] == te]

    assert digests(act, True) == digests(short, True) and digests(act, False) != digests(short, False)
    assert "w/o TE: 3 steps of each 10-step chunk" in (tmp_path / "short" / "table.md").read_text()
    assert "steps of each" not in (tmp_path / "act" / "table.md").read_text()
    with pytest.raises(ValueError, match="--execute-steps must be 1-10"):
        evaluate(untrained_ckpt, execute_steps=11, **kwargs)


def test_task_oracle_acts_as_a_prototype_that_names_the_true_task():
    """Routed by the oracle, MAE-ACT acts exactly as it does when psi is certain of that task, and psi's own
    belief is kept beside it."""
    from tensordict import TensorDict

    from maeact.keys import ACTION_PRED, PROTOTYPE_PROBS, TASK_PROBS
    from maeact.modules import ModelConfig
    from maeact.modules.oracle import with_task_oracle
    from maeact.modules.prototype import TaskPrototype

    torch.manual_seed(0)
    cfg = ModelConfig(observation="state", env_state_dim=21, hidden_dim=32, ff_dim=64, chunk_size=10, num_tasks=3,
                      queries="mixture", heads="task")  # fmt: skip
    policy = build_policy(cfg).eval()
    (prototype,) = [m for m in policy.modules() if isinstance(m, TaskPrototype)]
    obs = TensorDict({"observation": {"qpos": torch.randn(4, 14), "env_state": torch.randn(4, 21)}}, [4])

    def certain_of(task: int) -> TensorDict:  # psi made certain of ``task`` on every input: softmax one-hot
        with torch.no_grad():
            prototype.classifier.weight.zero_()
            prototype.classifier.bias.copy_(torch.full((3,), -1e4).index_fill(0, torch.tensor(task), 1e4))
            return policy(obs.clone())

    told, believed = certain_of(0), certain_of(2)
    with torch.no_grad():
        oracle = with_task_oracle(policy, 0)(obs.clone())  # psi still certain of task 2
    assert torch.equal(oracle[ACTION_PRED], told[ACTION_PRED])
    assert not torch.allclose(oracle[ACTION_PRED], believed[ACTION_PRED])
    assert torch.equal(oracle[TASK_PROBS], told[TASK_PROBS])
    assert torch.equal(oracle[PROTOTYPE_PROBS], believed[TASK_PROBS])
    with pytest.raises(ValueError, match="task index 3 is not one of the policy's 3 tasks"):
        with_task_oracle(policy, 3)


def test_eval_task_oracle_is_a_protocol_option(untrained_ckpt, tmp_path):
    """The oracle changes the episodes, is recorded in the protocol and named under the table; the accuracy it
    reports is still the prototype's (the untrained psi believes transfer cube in insertion episodes); a task
    outside the policy's has no true task to give."""
    kwargs = {"tasks": ["insertion"], "episodes": 2, "seeds": 1, "max_steps": 12, "temporal_ensemble": "on",
              "progress": False}  # fmt: skip
    plain = evaluate(untrained_ckpt, out=tmp_path / "plain", **kwargs)
    oracle = evaluate(untrained_ckpt, task_oracle=True, out=tmp_path / "oracle", **kwargs)
    assert oracle["protocol"]["task_oracle"] is True and "task_oracle" not in plain["protocol"]
    assert [e["digest"] for e in plain["episodes"]] != [e["digest"] for e in oracle["episodes"]]
    (believed,) = oracle["confusion"]["te"]["steps"]  # the insertion row: psi's beliefs, not the oracle's one-hot
    assert sum(believed) == 2 * 12 and believed[0] > 0 and oracle["episodes"][0]["task_accuracy"] < 1.0
    assert "task oracle: the true task" in (tmp_path / "oracle" / "table.md").read_text()
    assert "task oracle" not in (tmp_path / "plain" / "table.md").read_text()
    # re-run under the oracle: the same trajectory (digest-checked)
    same = {"episodes": 2, "seeds": 1, "max_steps": 12}  # the evaluation's protocol (its lockstep group)
    assert record_episode(untrained_ckpt, oracle["episodes"][1], tmp_path / "one.rrd", task_oracle=True, **same)
    with pytest.raises(RuntimeError, match="gave another trajectory"):  # without it, another episode
        record_episode(untrained_ckpt, oracle["episodes"][1], tmp_path / "two.rrd", **same)
    with pytest.raises(ValueError, match="stack_cube is not one of the policy's tasks"):
        evaluate(untrained_ckpt, tasks=["stack_cube"], task_oracle=True, progress=False)


def test_eval_records_rollouts(untrained_ckpt, tmp_path):
    report = evaluate(untrained_ckpt, tasks=["insertion"], episodes=1, seeds=1, max_steps=8, record=1,
                      temporal_ensemble="on", out=tmp_path, progress=False)  # fmt: skip
    rec = Recording(report["recording"])
    assert rec.episodes() == [0]
    steps, probs = rec.task_probs(0)
    assert len(steps) == 8 and set(probs) == {"transfer_cube", "insertion"}
    entities = rec.entities()
    assert "episode_0/camera/top" in entities and "episode_0/reward" in entities
    assert "episode_0/action_chunk/left_waist" in entities


def test_results_table_layout():
    stat = {"success": {"mean": 0.5, "std": 0.1}, "return": {"mean": 300.0, "std": 5.0}}
    report = {"name": "row", "summary": {"insertion": {"te": stat, "no_te": stat}, "transfer_cube": {"te": stat}}}
    lines = results_table([report]).splitlines()
    assert lines[2] == "| row | 0.50±0.10 | 300.0±5.0 | 0.50±0.10 | 300.0±5.0 | 0.50±0.10 | 300.0±5.0 | - | - |"


def test_eval_errors(untrained_ckpt, tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist; train one"):
        evaluate(tmp_path / "missing.pt", progress=False)
    with pytest.raises(ValueError, match="unknown task 'stack'"):
        evaluate(untrained_ckpt, tasks=["stack"], progress=False)
    with pytest.raises(ValueError, match="on\\|off\\|both"):
        evaluate(untrained_ckpt, temporal_ensemble="sometimes", progress=False)
    with pytest.raises(ValueError, match="--te-k must be a finite number"):
        evaluate(untrained_ckpt, ensemble_k=float("inf"), progress=False)


def test_the_rollout_hook_loads_the_evaluation_code_when_the_run_starts():
    """Not at the first rollout, hours in: a checkout changed meanwhile would be imported half-new beside the
    modules the run loaded at its start (an ImportError once ended a study row that way)."""
    fresh_python(
        "import sys",
        "from pathlib import Path",
        "from maeact.training.selection import EvaluateRollouts, RunState",
        "assert 'maeact.evaluation.driver' not in sys.modules",
        "EvaluateRollouts(RunState(steps=4), 2, lambda p: p, Path('.'), episodes=1, max_steps=2, loggers=[])",
        "assert 'maeact.evaluation.driver' in sys.modules",
    )


def test_trainer_evaluates_rollouts_every_n_steps(tiny_dataset_root, tmp_path):
    from maeact.training import train

    recipe = load_recipe(None, [f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp_path / 'cache'}",
                                "data.tasks=[transfer_cube,insertion]", "model.observation=state",
                                "model.queries=mixture", "model.heads=task", *TINY_MODEL, "train.steps=4",
                                "train.eval_every=2", "train.eval_episodes=1", "train.eval_max_steps=6",
                                "train.val_every=2", "train.device=cpu", "train.num_threads=2",
                                f"out={tmp_path / 'run'}"])  # fmt: skip
    run = train(recipe, progress=False)  # two threads: the selection rollouts go to two worker processes
    from maeact.evaluation import DEFAULT_GROUP

    for step in (2, 4):
        report = json.loads((run / "eval" / f"step_{step}" / "eval.json").read_text())
        assert set(report["summary"]) == {"transfer_cube", "insertion"}
        assert report["protocol"]["group"] == DEFAULT_GROUP  # the reported evaluation's lockstep groups
    curve = (run / "metrics" / "scalars" / "eval" / "success_insertion.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in curve] == ["2", "4"]


def test_shards_merged_equal_one_run(untrained_ckpt, tmp_path, capsys):
    from maeact.cli import main

    kwargs = {"episodes": 3, "seeds": 2, "max_steps": 8, "progress": False}
    whole = evaluate(untrained_ckpt, out=tmp_path / "whole", **kwargs)
    for i in range(3):
        evaluate(untrained_ckpt, out=tmp_path / f"shard{i}", shard=(i, 3), **kwargs)
    assert main(["eval-merge", *(str(tmp_path / f"shard{i}") for i in (2, 0, 1)), "--out", str(tmp_path / "m")]) == 0
    merged = json.loads((tmp_path / "m" / "eval.json").read_text())
    assert merged["episodes"] == whole["episodes"]  # same episodes, same order, same trajectory digests
    assert merged["summary"] == whole["summary"]
    assert merged["confusion"] == whole["confusion"]  # recomputed from the shards' episodes
    assert sum(map(sum, merged["confusion"]["te"]["steps"])) == 2 * 3 * 2 * 8  # tasks x episodes x seeds x steps
    assert (tmp_path / "m" / "table.md").read_text() == (tmp_path / "whole" / "table.md").read_text()
    assert main(["eval-merge", str(tmp_path / "shard0"), "--out", str(tmp_path / "bad")]) == 2
    assert "need every shard of 3 exactly once" in capsys.readouterr().err


def test_quickstart_smoke_runs_the_whole_job(tmp_path, capsys):
    from maeact.cli import main

    out = tmp_path / "qs"
    assert main(["quickstart", "--smoke", "--out", str(out), "--episodes", "2", "--eval-episodes", "1",
                 "--workers", "1"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "[4/4] recorded" in printed and f"rerun {out / 'eval' / 'rollouts.rrd'}" in printed
    report = json.loads((out / "eval" / "eval.json").read_text())
    assert set(report["summary"]) == {"transfer_cube", "insertion"} and report["weights"] == "ema"
    assert Recording(out / "eval" / "rollouts.rrd").metadata(0)["task"] == "transfer_cube"


@pytest.fixture(scope="module")
def image_ckpt(tiny_dataset_root, tmp_path_factory):
    """A real (untrained) ACT image checkpoint (24x32 top camera) with statistics from real episodes."""
    tmp = tmp_path_factory.mktemp("image_ckpt")
    recipe = load_recipe(None, ["name=tiny_images", f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp / 'c'}",
                                "data.tasks=[transfer_cube]", "model.observation=images", *TINY_MODEL])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="images", progress=False)
    torch.manual_seed(0)
    return save_checkpoint(
        tmp / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0
    )


def test_inference_precision_resolution():
    """auto: channels-last for image policies; bf16 on a native-bf16 CPU only for large images (batch 1 loses
    with small ones, bench/inference.py); explicit bools win."""
    from maeact.precision import cpu_has_native_bf16, resolve_inference_precision

    cpu = torch.device("cpu")
    assert resolve_inference_precision("auto", "auto", "state", cpu) == (False, False)
    assert resolve_inference_precision("auto", "auto", "images", cpu, (60, 80)) == (False, True)
    assert resolve_inference_precision("auto", "auto", "images", cpu) == (cpu_has_native_bf16(), True)  # 480x640
    assert resolve_inference_precision(True, False, "state", cpu) == (True, False)
    assert resolve_inference_precision(False, False, "images", cpu) == (False, False)


def test_eval_bf16_channels_last_runs_records_and_stays_deterministic(image_ckpt, tmp_path):
    """bf16 + channels-last rollouts of an image policy: recorded in the protocol, deterministic, and acting
    (nearly) as the fp32 policy does on the same observation; bad settings are refused."""
    kwargs = {"episodes": 1, "seeds": 1, "max_steps": 6, "temporal_ensemble": "on", "progress": False}
    fast = evaluate(image_ckpt, amp=True, channels_last=True, out=tmp_path / "fast", **kwargs)
    again = evaluate(image_ckpt, amp=True, channels_last=True, out=tmp_path / "again", **kwargs)
    plain = evaluate(image_ckpt, amp=False, channels_last=False, out=tmp_path / "plain", **kwargs)
    assert fast["protocol"]["amp"] is True and fast["protocol"]["channels_last"] is True
    assert plain["protocol"]["amp"] is False and plain["protocol"]["channels_last"] is False
    saved = json.loads((tmp_path / "fast" / "eval.json").read_text())
    assert saved["protocol"]["amp"] is True
    assert [e["digest"] for e in fast["episodes"]] == [e["digest"] for e in again["episodes"]]
    with pytest.raises(ValueError, match="amp must be true, false or auto"):
        evaluate(image_ckpt, amp="fast", **kwargs)


def test_evaluation_renders_with_the_training_data_multisampling(image_ckpt, tmp_path):
    """The processor's render settings reach the evaluation env: the same weights whose data was drawn with
    multisampling (the fixture's is drawn without) see other pixels, so play another episode."""
    from maeact.checkpoint import load_policy

    policy, recipe, processor = load_policy(image_ckpt)
    assert processor.render_settings("transfer_cube").multisample == 0
    render = {task: {**settings, "multisample": 4} for task, settings in processor.render.items()}
    msaa = save_checkpoint(tmp_path / "msaa.pt", recipe=recipe, policy=policy,
                           processor=dataclasses.replace(processor, render=render), step=0)  # fmt: skip
    assert load_policy(msaa)[2].render_settings("transfer_cube").multisample == 4
    kwargs = {"episodes": 1, "seeds": 1, "max_steps": 6, "temporal_ensemble": "on", "progress": False}
    drawn = [evaluate(ckpt, out=tmp_path / name, **kwargs)["episodes"][0]["digest"]
             for name, ckpt in (("plain", image_ckpt), ("msaa", msaa))]  # fmt: skip
    assert drawn[0] != drawn[1]


def test_deployed_policy_under_bf16_acts_in_fp32(image_ckpt):
    """Autocast stays inside the network: the chunk and the action leave in fp32, close to the fp32 policy's."""
    from tensordict import TensorDict

    from maeact.checkpoint import load_policy
    from maeact.deploy import DeployedPolicy
    from maeact.keys import ACTION_PRED

    policy, recipe, processor = load_policy(str(image_ckpt), "cpu")
    env_td = TensorDict(
        {
            "observation": TensorDict(
                {"qpos": torch.zeros(14), "images": {"top": torch.randint(0, 256, (3, 24, 32), dtype=torch.uint8)}},
                [],
            )
        },
        [],
    )
    fp32 = DeployedPolicy(policy, recipe, processor, "transfer_cube", temporal_ensemble=True)
    reference = fp32.act(env_td, first=True)
    cl_policy = policy.to(memory_format=torch.channels_last)
    fast = DeployedPolicy(cl_policy, recipe, processor, "transfer_cube", temporal_ensemble=True, amp=True,
                          channels_last=True)  # fmt: skip
    action = fast.act(env_td, first=True)
    assert action.dtype == torch.float32 and fast.tap.last[ACTION_PRED].dtype == torch.float32
    assert torch.allclose(action, reference, atol=0.05 * (reference.abs().max().item() + 1))


def test_episode_success_is_the_top_reward_stage_of_the_episodes_own_task():
    """The one success rule for report readers: a stage counts only when it is its task's top one."""
    from maeact.envs.tasks import get_task
    from maeact.evaluation.rollout import episode_success, reached_goal

    for task in ("insertion", "transfer_cube", "stack_cube"):
        top = get_task(task).max_reward
        assert episode_success({"task": task, "max_reward": top})
        assert not episode_success({"task": task, "max_reward": top - 1})
        assert reached_goal(task, top) and not reached_goal(task, 0)


def test_chunked_rollouts_render_only_the_observations_the_policy_reads(image_ckpt, monkeypatch):
    """Without temporal ensemble the policy reads one observation per chunk: only those are rendered, and the
    episode is the one of a rollout that renders every step (a recording does); with the ensemble every step
    is read, so rendered."""
    from maeact.envs.sim import Sim
    from maeact.evaluation.rollout import EpisodeJob, RolloutWorker

    renders: list[str] = []
    render = Sim.render
    monkeypatch.setattr(Sim, "render", lambda sim, camera: renders.append(camera) or render(sim, camera))
    worker = RolloutWorker()

    def episode(temporal_ensemble: bool, record: bool = False) -> tuple[str, int]:
        renders.clear()
        job = EpisodeJob(str(image_ckpt), "transfer_cube", EVAL_SEED_BASE, 0, temporal_ensemble, (48, 64), False,
                         max_steps=25, record=record)  # fmt: skip
        return worker.run(job).digest, len(renders)

    chunked, chunked_renders = episode(temporal_ensemble=False)
    assert chunked_renders == 3  # the reset's observation, then those of steps 10 and 20 (C = 10)
    assert episode(temporal_ensemble=False, record=True) == (chunked, 26)  # every step, the same episode
    assert episode(temporal_ensemble=True)[1] == 26


def _digests(report: dict) -> list[tuple]:
    return [(e["task"], e["seed"], e["episode"], e["temporal_ensemble"], e["digest"]) for e in report["episodes"]]


def test_lockstep_reports_are_the_same_for_any_worker_count_and_shard_split(untrained_ckpt, tmp_path):
    """At the default group size G (> 1): 1 and 2 workers, and 3 shards merged, report the same episodes (digests)
    and summary; G is in the protocol and its hash; the episodes are not batch 1's."""
    from maeact.evaluation import DEFAULT_GROUP, merge_reports

    assert DEFAULT_GROUP > 1
    kwargs = {"episodes": DEFAULT_GROUP + 1, "seeds": 1, "max_steps": 8, "progress": False}  # a padded group each
    one = evaluate(untrained_ckpt, workers=1, out=tmp_path / "w1", **kwargs)
    two = evaluate(untrained_ckpt, workers=2, out=tmp_path / "w2", **kwargs)
    shards = [evaluate(untrained_ckpt, shard=(i, 3), out=tmp_path / f"s{i}", **kwargs) for i in range(3)]
    merged = merge_reports(shards)
    assert _digests(one) == _digests(two) == _digests(merged) and one["summary"] == merged["summary"]
    assert len(one["episodes"]) == 2 * 2 * (DEFAULT_GROUP + 1)
    assert one["protocol"]["group"] == DEFAULT_GROUP and len(one["protocol"]["hash"]) == 40
    alone = evaluate(untrained_ckpt, group=1, out=tmp_path / "g1", **kwargs)
    assert alone["protocol"]["hash"] != one["protocol"]["hash"]
    assert {d[-1] for d in _digests(alone)}.isdisjoint(d[-1] for d in _digests(one))


def test_lockstep_g1_plays_the_batch_1_episodes_and_groups_resume_whole(untrained_ckpt, tmp_path):
    """A lockstep group of G = 1 is the episode played alone (the reports before groups); a group is the unit a
    stopped evaluation journals and a rerun reuses; a journal of another G is not resumed."""
    import hashlib

    from maeact.evaluation import EvalProtocol
    from maeact.evaluation.driver import load_checked
    from maeact.evaluation.lockstep import GroupPolicy, play_group
    from maeact.evaluation.plan import EpisodeGroup, plan_groups, plan_jobs
    from maeact.evaluation.rollout import RolloutWorker, start_td

    protocol = EvalProtocol(episodes=3, seeds=1, max_steps=8, temporal_ensemble="on", group=2)
    _, recipe, processor = load_checked(str(untrained_ckpt))
    groups = plan_groups(plan_jobs(str(untrained_ckpt), protocol.resolved(recipe), processor), 2)
    assert [len(g.jobs) for g in groups] == [2, 1, 2, 1]  # per task: a full group, then a padded one
    assert [g.size for g in groups] == [2] * 4
    five = EvalProtocol(episodes=5, seeds=2, max_steps=8, temporal_ensemble="on", group=4).resolved(recipe)
    cut = plan_groups(plan_jobs(str(untrained_ckpt), five, processor), 4)  # 10 a task: 3 groups of 4 at most
    assert [(len(g.jobs), g.size) for g in cut] == [(4, 4), (4, 4), (2, 4)] * 2  # 12 slots for 10, not fewer
    seven = EvalProtocol(episodes=5, seeds=2, max_steps=8, temporal_ensemble="on", group=8).resolved(recipe)
    cut = plan_groups(plan_jobs(str(untrained_ckpt), seven, processor), 8)  # 10 a task at G 8: 2 x 5, not 8 + 2
    assert [(len(g.jobs), g.size) for g in cut] == [(5, 5), (5, 5)] * 2
    assert [j.episode for g in cut[:2] for j in g.jobs] == [0, 1, 2, 3, 4] * 2  # consecutive, in report order
    worker = RolloutWorker()
    job = groups[0].jobs[0]
    # The lockstep loop at G = 1 (forced past play_group's shortcut) equals RolloutWorker.run.
    deployed, _, cameras = worker.deploy(job)
    env = worker.env(job.task, cameras, job.render_size, job.shadows, job.multisample, job.max_steps, slot=5)
    policy, td = GroupPolicy(deployed, 1, 1), env.reset(start_td(job))
    digest = hashlib.sha1()
    for t in range(env.max_steps):
        td["action"] = policy.act([td], first=t == 0)[0]
        td = env.step(td)
        digest.update(td["next", "observation", "qpos"].numpy().tobytes())
        td = td["next"]
    assert digest.hexdigest() == worker.run(job).digest == play_group(EpisodeGroup((job,), 1), worker)[0].digest

    def one_group_in(folder):
        def stop() -> bool:
            progress = journal_progress(folder)
            return progress is not None and progress.done >= 1

        return stop

    with pytest.raises(EvaluationStopped) as cut:
        evaluate(untrained_ckpt, protocol, out=tmp_path / "cut", stop=one_group_in(tmp_path / "cut"), progress=False)
    assert cut.value.done == 2 and cut.value.total == 6  # the first group's two episodes
    again = evaluate(untrained_ckpt, protocol, out=tmp_path / "cut", progress=False)
    whole = evaluate(untrained_ckpt, protocol, out=tmp_path / "whole", progress=False)
    assert again["resumed_episodes"] == 2 and _digests(again) == _digests(whole)
    with pytest.raises(EvaluationStopped):
        evaluate(
            untrained_ckpt, protocol, out=tmp_path / "other", stop=one_group_in(tmp_path / "other"), progress=False
        )
    (tmp_path / "cut").rename(tmp_path / "cut_done")
    (tmp_path / "other").rename(tmp_path / "cut")  # the journal of G = 2 ...
    other_g = evaluate(untrained_ckpt, protocol, group=3, out=tmp_path / "cut", progress=False)
    assert "resumed_episodes" not in other_g  # ... is not resumed at G = 3
    # A member of a lockstep group is re-run in its group, so recorded as the same trajectory.
    assert record_episode(untrained_ckpt, whole["episodes"][2], tmp_path / "one.rrd", protocol).is_file()
    # The policy's device counts as G does (its floating-point sums); a CPU digest is the one of the reports and
    # journals written before the device counted, so none of them is orphaned.
    resolved = protocol.resolved(recipe)
    before = hashlib.sha1(json.dumps(dataclasses.asdict(resolved), sort_keys=True).encode()).hexdigest()
    assert whole["protocol"]["hash"] == resolved.digest() == resolved.digest("cpu") == before
    assert resolved.digest("cuda:1") == resolved.digest("cuda") != before and "device" not in whole["protocol"]
    with pytest.raises(ValueError, match="--group must be a whole number >= 1"):
        EvalProtocol(group=0)
    with pytest.raises(TypeError, match="unknown evaluation protocol setting 'episode'"):
        evaluate(untrained_ckpt, episode=3, progress=False)


@pytest.fixture(scope="module")
def resized_image_ckpt(tiny_dataset_root, tmp_path_factory):
    """A real (untrained) ACT image checkpoint that sees 12x16 frames resized from the 24x32 renders."""
    tmp = tmp_path_factory.mktemp("resized_ckpt")
    recipe = load_recipe(None, ["name=tiny_resized", f"data.root={tiny_dataset_root}", f"data.cache_dir={tmp / 'c'}",
                                "data.tasks=[transfer_cube]", "model.observation=images", "data.image_size=[12,16]",
                                *TINY_MODEL])  # fmt: skip
    ds = TaskDatasets.build(recipe.data, chunk_size=10, observation="images", progress=False)
    torch.manual_seed(0)
    return save_checkpoint(
        tmp / "best.pt", recipe=recipe, policy=build_policy(recipe.model), processor=ds.processor, step=0
    )


def test_image_lockstep_resizes_the_group_at_once_and_no_episode_depends_on_its_group(
    resized_image_ckpt, tmp_path, monkeypatch
):
    """An image policy in lockstep: the group's frames are resized (and normalised) in one processor call per
    control step, not one per episode; an episode's trajectory is the same whichever episodes share its group
    and wherever it sits in it (padded rows included), and the report is identical for 1 and 2 workers and for
    1 and 2 shards."""
    import maeact.processor
    from maeact.evaluation import EvalProtocol, merge_reports
    from maeact.evaluation.driver import load_checked
    from maeact.evaluation.lockstep import play_group
    from maeact.evaluation.plan import EpisodeGroup, plan_jobs
    from maeact.evaluation.rollout import RolloutWorker

    ckpt, g = str(resized_image_ckpt), 3
    protocol = EvalProtocol(episodes=4, seeds=1, max_steps=6, temporal_ensemble="on", group=g)
    _, recipe, processor = load_checked(ckpt)
    jobs = plan_jobs(ckpt, protocol.resolved(recipe), processor)
    resized = []
    resize = maeact.processor.resize_images
    monkeypatch.setattr(maeact.processor, "resize_images", lambda x, size: resized.append(x.shape) or resize(x, size))
    worker, a = RolloutWorker(), jobs[0]
    layouts = {"first": [a, *jobs[1:g]], "last": [*jobs[2 : 2 + g - 1], a], "alone, padded": [a]}
    digests = {}
    for name, members in layouts.items():
        resized.clear()
        digests[name] = play_group(EpisodeGroup(tuple(members), g), worker)[members.index(a)].digest
        assert [tuple(s) for s in resized] == [(g, 3, 24, 32)] * 6  # the whole group, once a step
    assert len(set(digests.values())) == 1, digests
    monkeypatch.undo()
    kwargs = {"episodes": 4, "seeds": 1, "max_steps": 6, "temporal_ensemble": "on", "group": g, "progress": False}
    one = evaluate(ckpt, workers=1, out=tmp_path / "w1", **kwargs)
    two = evaluate(ckpt, workers=2, out=tmp_path / "w2", **kwargs)
    merged = merge_reports([evaluate(ckpt, shard=(i, 2), out=tmp_path / f"s{i}", **kwargs) for i in range(2)])
    assert _digests(one) == _digests(two) == _digests(merged) and one["episodes"][0]["digest"] == digests["first"]
