"""maeact study: the manifest (validated before torch, "did you mean"), the runner (slots, resumable, one runner
per study, killed anywhere), the submitit back-end (its local executor, and the sbatch it would write), status,
stop and the report."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from maeact.cli import main as cli
from maeact.data.collect import collect
from maeact.study.executors import SlurmParameters, SubmititExecutor, sbatch_script
from maeact.study.jobs import STAGES, TIMING_NAME, StageStopped, evaluate_stage, is_done, run_stage
from maeact.study.manifest import ManifestError, load_study
from maeact.study.report import report_study
from maeact.study.runner import run_study, runner_info
from maeact.study.status import study_status
from tests.scripts import ROOT, fresh_python

TINY = ["model.hidden_dim=32", "model.ff_dim=64", "model.enc_layers=1", "model.cvae_layers=1", "model.chunk_size=10",
        "model.observation=state", "train.steps=6", "train.batch_size=2", "train.val_every=3", "train.ckpt_every=1",
        "train.log_every=1", "train.eval_episodes=1", "train.eval_max_steps=20", "data.val_fraction=0.5",
        "train.ema=null"]  # fmt: skip
"""A toy state-only policy, 6 steps, a checkpoint every step (a kill loses at most one)."""


def write_study(folder: Path, **changes) -> Path:
    """A tiny study: separate-style ACT on transfer cube (reports last.pt) and MAE-ACT on both tasks (selection
    rollouts at steps 3 and 6, reports best_success.pt and last.pt), two training seeds each."""
    manifest = {
        "name": "tiny",
        "question": "does a toy study run end to end?",
        "runs": str(folder.parent / "runs"),
        "seeds": [0, 1],
        "data": {"state": {"root": str(folder.parent / "data"), "episodes": 2, "cameras": []}},
        "rows": {
            "act_cube": {"recipe": "mini/act_separate_transfer_cube", "overrides": TINY, "checkpoints": ["last"]},
            "mae_act": {"recipe": "mini/mae_act_ukh", "overrides": [*TINY, "train.eval_every=3"]},
        },
        "protocol": {
            "report": {"episodes": 1, "seed_groups": 2, "max_steps": 30, "checkpoints": ["best_success", "last"]}
        },
        "jobs": {"precision": "fp32", "threads": 1},
        "comparisons": [["act_cube", "mae_act"]],
    } | changes
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "study.yaml").write_text(yaml.safe_dump(manifest, sort_keys=False))
    return folder


def bad(tmp_path: Path, **changes) -> str:
    with pytest.raises(ManifestError) as info:
        load_study(write_study(tmp_path / "study", **changes))
    return str(info.value)


def test_a_manifest_names_its_jobs_and_folders(tmp_path):
    study = load_study(write_study(tmp_path / "study"))
    assert [j.key for j in study.jobs] == ["act_cube/seed0", "act_cube/seed1", "mae_act/seed0", "mae_act/seed1"]
    job = study.jobs[2]
    assert job.result_dir == str(tmp_path / "study" / "mae_act" / "seed0")
    assert job.run_dir == str(tmp_path / "runs" / "mae_act" / "seed0")
    assert "train.amp=false" in job.overrides and "train.num_threads=1" in job.overrides
    assert job.tasks == ("transfer_cube", "insertion") and study.tasks == {"state": ("transfer_cube", "insertion")}
    assert study.jobs[0].checkpoints == ("last",) and job.checkpoints == ("best_success", "last")
    parts = {"separate": {"parts": ["mini/act_separate_transfer_cube", "mini/act_separate_insertion"],
                          "overrides": TINY}}  # fmt: skip
    study = load_study(write_study(tmp_path / "parts", rows=parts, comparisons=[]))
    assert [j.unit for j in study.jobs] == ["act_separate_transfer_cube"] * 2 + ["act_separate_insertion"] * 2
    layout = study.layout()["separate"]
    assert layout.merged and layout.units == ("act_separate_transfer_cube", "act_separate_insertion")
    g1 = {"mae_act": {"recipe": "mini/mae_act_ukh", "overrides": TINY}, "mae_act_g1": {"recipe": "mini/mae_act_ukh",
          "overrides": [*TINY, "train.eval_group=1"], "group": 1}}  # fmt: skip
    study = load_study(write_study(tmp_path / "g1", rows=g1, comparisons=[]))
    assert [(j.unit, j.group) for j in study.jobs[::2]] == [("mae_act", None), ("mae_act_g1", 1)]


def test_bad_manifests_are_one_line_errors_that_name_the_fix(tmp_path):
    assert "did you mean 'protocol'" in bad(tmp_path, protocoll={})
    rows = {"mae_act": {"recipe": "mini/mae_act_ukh", "overides": []}}
    assert "unknown key 'rows.mae_act.overides'" in bad(tmp_path, rows=rows, comparisons=[])
    assert "did you mean 'rows.mae_act.overrides'" in bad(tmp_path, rows=rows, comparisons=[])
    assert "not found" in bad(tmp_path, rows={"x": {"recipe": "mini/nope"}}, comparisons=[])
    assert "did you mean 'mae_act'" in bad(tmp_path, comparisons=[["act_cube", "mae_actt"]])
    assert "'recipe' (one policy) or 'parts'" in bad(tmp_path, rows={"x": {}}, comparisons=[])
    multi = {"x": {"parts": ["mini/act_unified"]}}
    assert "a part is a one-task recipe" in bad(tmp_path, rows=multi, comparisons=[])
    assert "did you mean 'bf16'" in bad(tmp_path, jobs={"precision": "bf61"})
    assert "unknown recipe key 'model.hiden_dim'" in bad(
        tmp_path, rows={"x": {"recipe": "mini/mae_act_ukh", "overrides": ["model.hiden_dim=8"]}}, comparisons=[]
    )
    assert "temporal_ensemble must be one of" in bad(tmp_path, protocol={"report": {"temporal_ensemble": "sometimes"}})
    assert "rows.x.group must be >= 1" in bad(tmp_path, rows={"x": {"recipe": "mini/mae_act_ukh", "group": 0}},
                                              comparisons=[])  # fmt: skip
    assert "train.eval_group must be >= 1" in bad(
        tmp_path, rows={"x": {"recipe": "mini/mae_act_ukh", "overrides": ["train.eval_group=0"]}}, comparisons=[]
    )
    unrouted = {"x": {"recipe": "mini/act_unified", "task_oracle": True}}
    assert "rows.x.task_oracle: mini/act_unified routes nothing by the task" in bad(tmp_path, rows=unrouted,
                                                                                   comparisons=[])  # fmt: skip
    assert "'act_cube@oracle' is no row" in bad(tmp_path, comparisons=[["act_cube", "act_cube@oracle"]])


def test_the_cli_reports_a_missing_study_in_one_line(tmp_path, capsys):
    assert cli(["study", "status", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert "nope does not exist; a study is a folder holding study.yaml" in err


@pytest.mark.simulation  # a fresh interpreter or processes
def test_the_committed_manifests_validate_without_torch():
    done = fresh_python(
        "import sys",
        "from maeact.study.manifest import load_study",
        "for name in ('cpu-study-2', 'six-tasks'):",
        "    study = load_study(f'studies/{name}')",
        "    print(name, len(study.jobs))",
        "assert 'torch' not in sys.modules, 'a manifest check imported torch'",
    )
    counts = dict(line.split() for line in done.stdout.splitlines())
    assert int(counts["cpu-study-2"]) > 50 and int(counts["six-tasks"]) > 20


def test_train_list_names_every_recipe_a_committed_study_uses(capsys):
    from maeact.config import RECIPES_DIR

    assert cli(["train", "--list"]) == 0
    listed = {line.split()[0] for line in capsys.readouterr().out.splitlines()}
    for name in ("cpu-study-2", "six-tasks"):
        for job in load_study(ROOT / "studies" / name, check_recipes=False).jobs:
            path = Path(job.recipe)
            shipped = path.is_relative_to(RECIPES_DIR)
            named = path.relative_to(RECIPES_DIR if shipped else ROOT).with_suffix("").as_posix()
            assert named in listed, named
            assert shipped == named.startswith("mini/") and ("/study/" not in job.recipe)


def test_the_sbatch_file_carries_the_requested_resources(tmp_path):
    text = sbatch_script(SlurmParameters("gpu", gpus_per_job=1, time_min=120, mem_gb=32, cpus_per_job=4), tmp_path)
    for line in ("#SBATCH --partition=gpu", "#SBATCH --gpus-per-node=1", "#SBATCH --time=120", "#SBATCH --mem=32GB",
                 "#SBATCH --cpus-per-task=4", "#SBATCH --signal=USR2@120", "#SBATCH --job-name=maeact"):  # fmt: skip
        assert line in text, line
    assert "--open-mode=append" in text  # a requeued job appends to its logs


def _digests(folder: Path) -> dict[str, list]:
    """Every job's reported episodes (start seed, mode, trajectory digest) by job and checkpoint."""
    out = {}
    for report in sorted(folder.glob("*/seed*/eval.json")) + sorted(folder.glob("*/seed*/last/eval.json")):
        episodes = json.loads(report.read_text())["episodes"]
        out[str(report.relative_to(folder))] = [(e["seed"], e["temporal_ensemble"], e["digest"]) for e in episodes]
    return out


def _tables(folder: Path) -> str:
    return (folder / "results.md").read_text().split("## Success rate", 1)[1]


def _wait(condition, timeout: float, what: str) -> None:
    end = time.time() + timeout
    while not condition():
        if time.time() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.2)


def _in_process(cmd: list[str], env: dict, log: Path) -> int:
    """A stage's ``maeact`` command run in this process, its output into ``log`` (what ``run_stage`` spawns; a
    reference run needs no interpreter of its own: the same seed trains the same run in any process)."""
    assert cmd[1:3] == ["-m", "maeact.cli"] and env["OMP_NUM_THREADS"] == "1", cmd
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as out, contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        return cli(cmd[3:])


SELECTED_ONLY = {"report": {"episodes": 1, "seed_groups": 2, "max_steps": 30, "checkpoints": ["best_success"]}}
"""The killed study's reported protocol: the selected checkpoint only (one evaluation process a job, not two)."""


@pytest.mark.slow
def test_a_study_killed_half_way_redoes_nothing_and_reports_as_an_uninterrupted_one(tmp_path):
    """One training seed, one slot: act_cube/seed0 trains and is evaluated, then mae_act/seed0 trains and is killed
    (SIGKILL to the runner), stopped (``maeact study stop``) and resumed through submitit's local executor;
    running stages side by side is the failed-stage test's."""
    study_dir = write_study(tmp_path / "a" / "study", protocol=SELECTED_ONLY, seeds=[0])
    study = load_study(study_dir)
    for task in ("transfer_cube", "insertion"):  # the data here, in this process (the runner collecting what is
        # missing is the failed-stage test's): the runner finds it complete and starts no collection
        collect(task, 2, tmp_path / "a" / "data" / f"sim_{task}_scripted", seed=0, cameras=(), progress=False)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "maeact.cli", "study", "run", str(study_dir), "--slots", "1"]
    runner = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    first, killed = study.jobs  # act_cube/seed0 (done before the second starts), then mae_act/seed0
    checkpoint = Path(killed.run_dir) / "last.pt"
    _wait(lambda: checkpoint.is_file() or runner.poll() is not None, 600, "mae_act/seed0 to train")
    assert runner.poll() is None, runner.stdout.read().decode()[-3000:]
    done_before = {j.key: (Path(j.result_dir) / TIMING_NAME).stat().st_mtime_ns for j in study.jobs
                   if (Path(j.result_dir) / TIMING_NAME).is_file()}  # fmt: skip
    assert first.key in done_before and killed.key not in done_before
    runner.send_signal(signal.SIGKILL)
    runner.wait()
    said = runner.stdout.read().decode()
    assert "data insertion: 2 episodes in" in said and "\ncollect " not in said  # complete: checked, not collected
    _wait(lambda: runner_info(study) is None, 120, "the killed runner's jobs to stop")  # they wrote last.pt
    assert "stopped" in study_status(study) or "training" not in study_status(study)

    # rerun, and stop it with `maeact study stop` while it trains: every stage writes its progress and ends
    runner = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    log = Path(study.runs_root) / ".study" / "logs" / "mae_act_seed0.train.log"
    _wait(lambda: log.read_text().count("$ ") == 2 or runner.poll() is not None, 300, "the second launch")
    time.sleep(3)
    assert cli(["study", "stop", str(study_dir)]) == 0
    assert runner.wait(timeout=300) == 130  # KeyboardInterrupt's status: stopped, not failed
    _wait(lambda: runner_info(study) is None, 120, "the stopped jobs to end")
    assert "stopped" in study_status(study) or "2 of 2 jobs done" in study_status(study)

    # resumed to its end through submitit's local executor (the Slurm path's job functions, pickled and run in
    # submitit's processes)
    executor = SubmititExecutor(tmp_path / "a" / "submitit", cluster="local", slots=1, study="tiny")
    assert run_study(study, executor) == 0
    for key, mtime in done_before.items():  # finished jobs were not redone
        assert (study_dir / key / TIMING_NAME).stat().st_mtime_ns == mtime
    train_log = (Path(study.runs_root) / ".study" / "logs" / "mae_act_seed0.train.log").read_text()
    assert train_log.count("$ ") >= 2 and "resume=true" in train_log  # the killed training resumed from last.pt
    assert "2 of 2 jobs done" in study_status(study)
    assert cli(["study", "run", str(study_dir)]) == 0  # a rerun of a finished study does nothing

    # The killed job trained again from scratch and evaluated, uninterrupted, its stages in this process
    data = {"state": {"root": str(tmp_path / "a" / "data"), "episodes": 2, "cameras": []}}
    twin_dir = write_study(tmp_path / "b" / "study", runs=str(tmp_path / "b" / "runs"), data=data,
                           protocol=SELECTED_ONLY, seeds=[0])  # fmt: skip
    twin = load_study(twin_dir)
    twin_job = next(j for j in twin.jobs if j.key == killed.key)
    for stage in STAGES:
        run_stage(twin_job, stage, twin.config.protocol.report, tmp_path / "b" / "logs", spawn=_in_process)
    ours, theirs = _digests(study_dir), _digests(twin_dir)
    assert theirs and all(ours[k] == v for k, v in theirs.items())  # same episodes, bit for bit

    # and the report of the interrupted study equals one whose killed job ran uninterrupted
    reference = tmp_path / "c" / "study"
    shutil.copytree(study_dir, reference, ignore=shutil.ignore_patterns("results.md", "figures"))
    shutil.rmtree(reference / killed.unit / f"seed{killed.seed}")
    shutil.copytree(twin_dir / killed.unit / f"seed{killed.seed}", reference / killed.unit / f"seed{killed.seed}")
    report_study(study)
    report_study(load_study(reference), figures=False)  # its tables are what is compared
    assert _tables(study_dir) == _tables(reference)
    assert "| act_cube | mae_act |" in _tables(study_dir)  # the declared comparison
    assert (study_dir / "figures" / "curves.png").stat().st_size > 10_000


@pytest.mark.simulation
def test_a_task_oracle_row_reports_its_oracle_evaluation_as_a_row(tiny_dataset_root, tmp_path):
    """``task_oracle: true``: the evaluate stage also plays the selected checkpoint with ``--task-oracle`` (the
    same episodes, the true task routing the decoder), the results hold ``oracle/eval.json`` and its time, and
    the report has the row ``<row>@oracle``, comparable with the row. The stages run in this process."""
    rows = {"mae_act": {"recipe": "mini/mae_act_ukh", "overrides": [*TINY, "train.eval_every=3"], "task_oracle": True}}
    data = {"state": {"root": str(tiny_dataset_root), "episodes": 2, "cameras": []}}
    study = load_study(write_study(tmp_path / "study", rows=rows, data=data, seeds=[0], protocol=SELECTED_ONLY,
                                   comparisons=[["mae_act", "mae_act@oracle"]]))  # fmt: skip
    job = study.jobs[0]
    for stage in STAGES:
        run_stage(job, stage, study.config.protocol.report, tmp_path / "logs", spawn=_in_process)
    results = Path(job.result_dir)
    own, oracle = (json.loads((results / sub / "eval.json").read_text()) for sub in ("", "oracle"))
    assert oracle["protocol"]["task_oracle"] is True and not own["protocol"].get("task_oracle")
    same = ("task", "seed", "episode", "temporal_ensemble")  # with TE only (the protocol's oracle modes)
    with_te = [[e[k] for k in same] for e in own["episodes"] if e["temporal_ensemble"]]
    assert [[e[k] for k in same] for e in oracle["episodes"]] == with_te and with_te
    timing = json.loads((results / TIMING_NAME).read_text())
    assert timing["eval_oracle_s"] is not None
    assert timing["train_stage_s"] >= timing["train_s"]  # the launches' wall: start-up and the last rollout too
    report_study(study, figures=False)
    tables = _tables(study.folder)
    assert "| mae_act@oracle |" in tables and "| mae_act | mae_act@oracle |" in tables
    assert is_done(job)
    (results / "oracle" / "eval.json").unlink()  # as if task_oracle had been added after the job ran
    assert not is_done(job)  # the next `maeact study run` plays the oracle evaluation


def test_a_stopped_evaluation_launch_counts_in_the_jobs_evaluation_time(tmp_path):
    """A stopped launch's episodes are journalled and not played again, so its time is part of ``eval_s`` (as a
    stopped training launch's is of ``train_stage_s``)."""
    study = load_study(write_study(tmp_path / "study", protocol=SELECTED_ONLY, seeds=[0]))
    job = study.jobs[0]
    run = Path(job.run_dir)
    run.mkdir(parents=True)
    (run / f"{job.checkpoints[0]}.pt").touch()  # the stage checks it exists; the stopped launch never reads it

    def stopped_after_a_while(cmd: list[str], env: dict, log: Path) -> int:
        time.sleep(0.3)
        return 128 + signal.SIGTERM

    for _ in range(2):
        with pytest.raises(StageStopped):
            evaluate_stage(job, study.config.protocol.report, tmp_path / "logs", spawn=stopped_after_a_while)
    assert json.loads((run / ".study_clock.json").read_text())["eval_s"] >= 0.6


def test_a_second_runner_is_refused_in_one_line(tmp_path):
    study = load_study(write_study(tmp_path / "study"))
    from maeact.study.runner import StudyLock

    lock = StudyLock(study)
    try:
        with pytest.raises(RuntimeError, match=r"already being run \(pid \d+ on .*maeact study stop"):
            StudyLock(study)
        assert runner_info(study)["pid"] == os.getpid()
    finally:
        lock.release()
    assert runner_info(study) is None


@pytest.mark.simulation
def test_a_failed_stage_is_reported_with_its_status_and_log_and_the_others_go_on(tmp_path, capsys):
    """Two rows in two slots, side by side: one's evaluation fails, the other's job is done all the same."""
    rows = {
        "no_selection": {
            "recipe": "mini/act_separate_transfer_cube",
            "overrides": [*TINY, "train.steps=2"],
            "checkpoints": ["best_success"],
        },  # trained without selection rollouts: no such file
        "fine": {
            "recipe": "mini/act_separate_transfer_cube",
            "overrides": [*TINY, "train.steps=2"],
            "checkpoints": ["last"],
        },
    }
    study_dir = write_study(tmp_path / "study", rows=rows, comparisons=[], seeds=[0])
    assert cli(["study", "run", str(study_dir), "--slots", "2"]) == 2
    captured = capsys.readouterr()
    assert "some jobs of tiny failed" in captured.err
    assert captured.out.index("start  fine/seed0 train") < captured.out.index("done   ")  # side by side
    status = study_status(load_study(study_dir))
    assert "failed     evaluate exited with status 1" in status and "no_selection_seed0.evaluate.log" in status
    assert "1 of 2 jobs done" in status
    log = next((tmp_path / "runs" / ".study" / "logs").glob("no_selection_seed0.evaluate.log")).read_text()
    assert "best_success.pt does not exist" in log and "train.eval_every > 0" in log


def test_a_requeued_submitit_job_resubmits_the_same_stage(tmp_path):
    from submitit.helpers import DelayedSubmission

    from maeact.study.worker import StageTask

    study = load_study(write_study(tmp_path / "study"))
    task = StageTask(study.jobs[0], "train", study.config.protocol.report, str(tmp_path / "logs"))
    again = task.checkpoint()  # what submitit calls on preemption or timeout
    assert isinstance(again, DelayedSubmission) and again.function is task
    assert StageTask.from_json(task.to_json()) == task  # what the local slots pass to their worker


def test_migrate_turns_per_scalar_csvs_into_one_metrics_file(tmp_path, capsys):
    run = tmp_path / "old" / "row" / "seed0"
    (run / "metrics" / "train").mkdir(parents=True)
    (run / "metrics" / "eval").mkdir()
    (run / "metrics" / "train" / "l1.csv").write_text("10,0.5\n20,0.25\n")
    (run / "metrics" / "eval" / "success_insertion.csv").write_text("20,0.4\n")
    (run / "eval.json").write_text("{}")
    (run / "timing.txt").write_text("recipe study/x\nseed 0\ntrain_s 12\ncommand bash scripts/study_row.sh x 0\n")
    from maeact.analysis.metrics import load_metrics

    before = load_metrics(run)
    assert cli(["study", "migrate", str(tmp_path / "old")]) == 0
    assert not (run / "metrics").exists() and load_metrics(run) == before
    assert json.loads((run / TIMING_NAME).read_text()) == {"recipe": "study/x", "seed": 0, "train_s": 12,
                                                           "command": "bash scripts/study_row.sh x 0"}  # fmt: skip
    assert cli(["study", "migrate", str(tmp_path / "old")]) == 0
    assert "already migrated" in capsys.readouterr().out


def test_the_guides_example_study_validates(tmp_path, monkeypatch):
    import re

    doc = (ROOT / "docs" / "studies.md").read_text()
    blocks = re.findall(r"```yaml\n(.*?)```", doc, re.S)
    recipe = next(b for b in blocks if b.startswith("# studies/my-study/recipes/"))
    manifest = next(b for b in blocks if b.startswith("# studies/my-study/study.yaml"))
    study_dir = tmp_path / "my-study"
    (study_dir / "recipes").mkdir(parents=True)
    (study_dir / "recipes" / "mae_act_ukh_free_bits.yaml").write_text(recipe)
    (study_dir / "study.yaml").write_text(manifest)
    monkeypatch.chdir(ROOT)  # the example names the second study's recipes by their path from the repository
    study = load_study(study_dir)
    assert [r for r in study.config.rows] == ["act_separate", "mae_act_ukh", "mae_act_ukh_free_bits", "mae_act_ukh_kl1"]
    assert len(study.jobs) == 13 and study.layout()["act_separate"].merged
