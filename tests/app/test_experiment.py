"""`smil experiment table2` end to end on a tiny configuration (one variant, one epoch, one
trial of one task, two DART iterations and one of HG-DAgger), and resumed from its
finished steps; and with two looks, each collected apart and pooled."""

import json

import pytest

from tests.cli import smil as run_smil
from tests.cli import smil_here

# the networks small (32 x 24) where the collection's own (the preset's) need not be; a
# collection seed of its own (other published tests collect at 0); the expert taking doors the
# shortest way (the square rule, the default, is the one the other tests collect with)
TINY = ["--collect-seed", "2", "--doors", "shortest",
        "--variants", "smil", "--train-seeds", "1", "--trials", "1", "--episodes", "3",
        "--input-size", "32x24", "--crop-shift-x", "0", "--steer-weight", "2",
        "--dart-iterations", "2", "--dart-epochs", "1", "--epochs", "1", "--tasks", "to_hallway",
        "--clutter", "random", "--starts", "spread", "--flip-tasks", "all",
        "--dagger-iterations", "1", "--dagger-runs", "1", "--size", "64x48"]


def smil(*args):
    return run_smil(*args, check=False, timeout=600)


def test_table2_runs_end_to_end_and_resumes_from_its_finished_steps(tmp_path):
    from app.experiment import COLLECT_SEED_STRIDE, DAGGER_SEED
    from sim.tasks import TASKS
    from storage.datadir import DataDir
    from storage.reader import EpisodeReader
    from tests.storage.helpers import record
    from trainer.checkpoint import load_checkpoint
    from trainer.config import DEFAULT_FLIP_TASKS

    data, out = tmp_path / "data", tmp_path / "out"
    leftover = record(DataDir(data), n=10)  # a collection that was cut short
    p = smil("experiment", "table2", *TINY, "--data", str(data), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "DART 0: 1 episodes of an unfinished collection set aside" in p.stderr
    assert DataDir(data).catalog.episode(leftover.id).deleted  # restorable, never trained on
    table = json.loads((out / "table2.json").read_text())
    assert table["protocol"] == "paper" and table["test_floors"] == ["floor1"]
    assert table["train_floors"] == ["floor3"] and table["trials_per_floor"] == 1
    cell = table["variants"]["smil"]["to_hallway"]
    assert set(cell) == {"rate", "ci95", "trials", "mean_duration_s", "std_duration_s"}
    assert cell["trials"] == 1 and 0 <= cell["ci95"][0] <= cell["rate"] <= cell["ci95"][1] <= 1
    assert table["per_floor"]["floor1"]["smil"]["to_hallway"]["trials"] == 1
    assert table["paper"]["smil"]["to_hallway"] == 0.6
    assert table["per_train_seed"]["smil"]["0"]["to_hallway"] == cell["rate"]
    assert "| smil |" in (out / "table2.md").read_text()
    assert (out / "fig4-durations.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # each evaluated task's trials drawn on the floor from above, paths and ends
    assert [p.name for p in (out / "traces").iterdir()] == ["eval-smil-0-32x24-floor1-to_hallway.png"]

    # DART: iteration 0 without noise, iteration 1 with the Σ_α estimated after it
    first, second, corrected = table["collection"]
    assert first["iteration"] == 0 and second["iteration"] == 1
    assert first["estimate"]["trace_alpha"] > 0 and "estimate" not in second
    iterations = {it.iteration: it for it in DataDir(data).catalog.dart_iterations()}
    assert sorted(iterations) == [0, 1]
    assert iterations[1].sigma_alpha == first["estimate"]["sigma_alpha"]
    kept = DataDir(data).catalog.episodes(deleted=False)
    demos = [e for e in kept if e.mode == "expert"]
    assert sorted(e.dart_iteration for e in demos) == [0] * 8 + [1] * 4  # 2 + 1 per task
    with EpisodeReader(DataDir(data).root / demos[0].file) as r:  # among rearranged clutter
        assert r.meta.extra["clutter"] and r.meta.map == "floor3"
        assert r.meta.extra["starts"] == "spread"  # the goal tasks near their goal
    assert "collection seed 2" in (out / "table2.md").read_text()
    assert "the expert taking doors the shortest way" in (out / "table2.md").read_text()

    # then HG-DAgger: a policy on those drove one run a task under the expert's watch
    runs = [e for e in kept if e.mode == "autonomous"]
    assert corrected["iteration"] == 1 and corrected["episodes"] == 4
    assert sorted(corrected["episode_ids"]) == sorted(e.id for e in runs)
    assert sorted(e.task for e in runs) == sorted(["traverse_hallway", "traverse_classroom",
                                                   "to_classroom", "to_hallway"])
    assert corrected["interventions"] == sum(e.interventions for e in runs)
    assert all(e.autonomy is not None for e in runs)
    with EpisodeReader(DataDir(data).root / runs[0].file) as r:  # the policy among them too
        assert r.meta.extra["clutter"] and r.meta.extra["checkpoint"] == corrected["checkpoint_id"]
    # collection seed 2's demonstrations and HG-DAgger runs: seeds of its own, none of seed 0's
    seeds = {}
    for e in demos + runs:
        with EpisodeReader(DataDir(data).root / e.file) as r:
            seeds.setdefault(e.mode, []).append(int(r.meta.extra["seed"]) - 2 * COLLECT_SEED_STRIDE)
            assert r.meta.extra["expert_doors"] == "shortest"  # the expert and the safety driver
    assert all(0 <= s < DAGGER_SEED for s in seeds["expert"])
    assert all(DAGGER_SEED <= s < COLLECT_SEED_STRIDE for s in seeds["autonomous"])
    [row] = DataDir(data).catalog.dagger_iterations()  # what the page's DART panel shows
    assert row.iteration == 1 and row.checkpoint_id == corrected["checkpoint_id"]
    policy = DataDir(data).catalog.checkpoint(row.checkpoint_id)
    # the collection's own policy flips what the trainer flips, whatever the variants do
    assert load_checkpoint(data / policy.path).config.flip_tasks == DEFAULT_FLIP_TASKS
    assert "DAgger 1: 4 runs" in (out / "table2.md").read_text()

    # where the time went: every step keeps what it took, the table sums them by kind
    timing = table["time"]
    assert set(timing["seconds"]) == {"collect", "dagger", "train", "eval"}
    assert all(v > 0 for v in timing["seconds"].values()) and timing["untimed_steps"] == 0
    assert timing["total_s"] == pytest.approx(sum(timing["seconds"].values()), abs=0.2)
    assert timing["steps"] == 5  # two DART iterations, one HG-DAgger, one training, one evaluation
    assert json.loads((out / "steps" / "train-smil-0-32x24.json").read_text())["seconds"] > 0
    assert "Time: the whole run's steps took" in (out / "table2.md").read_text()
    assert "the whole run's steps took" in p.stderr

    # as if it was stopped while the policy drove under watch, and again while evaluating:
    # the attempt's runs are set aside (restorable), the step is done again; and another
    # variant asked for on the way trains on the same data in steps of its own
    (out / "steps" / "dagger-1.json").unlink()
    (out / "steps" / "eval-smil-0-32x24-floor1.json").unlink()
    # and a step from before step times were kept
    older = out / "steps" / "collect-1.json"
    older.write_text(json.dumps({k: v for k, v in json.loads(older.read_text()).items()
                                 if k != "seconds"}))
    again = smil("experiment", "table2", *TINY, "--variants", "smil,plain", "--data", str(data),
                 "--out", str(out), "--json")
    assert again.returncode == 0, again.stderr
    assert "DAgger 1: 4 episodes of an unfinished collection set aside" in again.stderr
    spent = again.stderr.split("this run spent")[1].split(";")[0]
    assert "3 steps were already done; this run spent dagger" in again.stderr
    assert "collect" not in spent and "train" in spent  # smil's training kept, plain's done
    both = json.loads(again.stdout)
    assert list(both["variants"]) == ["smil", "plain"]
    assert both["variants"]["smil"] == table["variants"]["smil"]  # the same starts, same policy
    # the whole run's time: the kept steps' from the first run, the redone and new ones' now
    kept_time, now = table["time"]["seconds"], both["time"]
    assert now["steps"] == 7 and now["untimed_steps"] == 1  # smil's 5, plain's training and evaluation
    assert 0 < now["seconds"]["collect"] < kept_time["collect"]  # collect-1's time is not known
    assert now["seconds"]["train"] > kept_time["train"]  # plain's training beside smil's
    assert "1 of 7 steps from before step times were kept" in again.stderr
    catalog = DataDir(data).catalog
    assert all(catalog.episode(e.id).deleted for e in runs)
    assert len([e for e in catalog.episodes(deleted=False) if e.mode == "autonomous"]) == 4
    assert [r.iteration for r in catalog.dagger_iterations()] == [1]  # replaced, not doubled

    # the same trainings driven with the mirror image's second opinion: evaluations of their own
    mirror = smil("experiment", "table2", *TINY, "--mirror-tasks", "to_hallway", "--data", str(data),
                  "--out", str(out), "--json")
    assert mirror.returncode == 0, mirror.stderr
    spent = mirror.stderr.split("this run spent")[1].split(";")[0]
    assert spent.startswith(" eval") and "train" not in spent  # the trained checkpoint, driven again
    assert (out / "steps" / "eval-smil-0-32x24-mirror-toh-floor1.json").is_file()
    assert "driven with the command of to_hallway averaged with the mirror image's" in \
        (out / "table2.md").read_text()
    assert json.loads(mirror.stdout)["plan"]["mirror_tasks"] == ["to_hallway"]
    # the weights' moving average is another network: trained and driven beside, nothing collected
    averaged = smil("experiment", "table2", *TINY, "--ema", "0.9", "--variants", "smil",
                    "--data", str(data), "--out", str(out))
    assert averaged.returncode == 0, averaged.stderr
    spent = averaged.stderr.split("this run spent")[1].split(";")[0]
    assert "train" in spent and "collect" not in spent and "dagger" not in spent
    assert load_checkpoint(out / "checkpoints" / "smil-0-32x24-ema0.9.safetensors").config.ema == 0.9
    # so is one in bf16, on the same collection, said in the table; the collection's own
    # policies stay fp32 (its HG-DAgger iteration, done again here as if cut short, trains fp32)
    [before] = DataDir(data).catalog.dagger_iterations()
    (out / "steps" / "dagger-1.json").unlink()
    mixed = smil("experiment", "table2", *TINY, "--precision", "bf16", "--variants", "smil",
                 "--data", str(data), "--out", str(out))
    assert mixed.returncode == 0, mixed.stderr
    spent = mixed.stderr.split("this run spent")[1].split(";")[0]
    assert "train" in spent and "dagger" in spent and "collect" not in spent
    bf16 = load_checkpoint(out / "checkpoints" / "smil-0-32x24-bf16.safetensors").config
    assert bf16.cpu_precision == "bf16" and bf16.ema == 0.0
    assert (out / "steps" / "eval-smil-0-32x24-bf16-floor1.json").is_file()
    assert "the variants trained and driven in bf16 mixed precision" in (out / "table2.md").read_text()
    [row] = DataDir(data).catalog.dagger_iterations()
    redone = DataDir(data).catalog.checkpoint(row.checkpoint_id)
    assert row.checkpoint_id != before.checkpoint_id
    assert load_checkpoint(data / redone.path).config.cpu_precision == "fp32"

    first_config = load_checkpoint(out / "checkpoints" / "smil-0-32x24.safetensors").config
    assert first_config.members == 1 and first_config.crop_shift_x == 0.0  # the plan's crop
    assert first_config.steer_weight == 2.0  # and loss
    assert first_config.flip_tasks == TASKS  # and mirrored images

    # what cannot be is said before anything runs
    tiny = smil_here("experiment", "table2", *TINY, "--input-size", "8x8", "--data", str(data),
                     "--out", str(out), check=False)
    assert tiny.returncode == 2 and "input size must be 16 to 1024" in tiny.stderr
    changed = smil_here("experiment", "table2", *TINY[:-6], "--trials", "2", "--data", str(data),
                        "--out", str(out), check=False)
    assert changed.returncode == 2 and "another plan" in changed.stderr and "trials" in changed.stderr


def test_each_network_of_a_plan_has_steps_of_its_own():
    from app.experiment import Plan

    assert Plan().training_kind == ""  # the preset's network
    assert Plan(members=2).training_kind == "-x2"
    assert Plan(input_size=(48, 36)).training_kind == "-48x36"
    assert Plan(backbone="lite", input_size=(160, 120), members=3).training_kind == "-lite-160x120-x3"
    # the preset's own network named out loud reuses the preset's steps
    assert Plan(backbone="compact", input_size=(80, 60)).training_kind == ""
    assert Plan(preset="paper", backbone="compact").training_kind == "-compact"
    assert Plan(ema=0.998, members=3).training_kind == "-ema0.998-x3"  # the average is another network
    assert Plan(ema=0.998, precision="bf16").training_kind == "-ema0.998-bf16"  # and bf16's
    assert Plan(precision="fp32").training_kind == ""
    with pytest.raises(ValueError, match="--precision must be one of fp32, bf16"):
        Plan(precision="auto")  # resolved before a plan is made (the CLI does)
    # evaluations with the mirror image's second opinion are steps of their own, trainings not
    assert Plan().evaluation_kind == ""
    assert Plan(mirror_tasks=("to_hallway", "traverse_classroom")).evaluation_kind == "-mirror-tc-toh"
    with pytest.raises(ValueError, match="--mirror-tasks: unknown task fly; expected some of"):
        Plan(mirror_tasks=("to_hallway", "fly"))  # a plan built without the CLI (the page's jobs)
    with pytest.raises(ValueError, match="--backbone must be one of compact, lite, resnet18"):
        Plan(backbone="tiny")


def _plan_written_without(path, name: str) -> None:
    """A plan.json as a run from before the field `name` existed wrote it."""
    import dataclasses

    from app.experiment import Plan

    old = json.loads(json.dumps(dataclasses.asdict(Plan())))
    del old[name]
    (path / "plan.json").write_text(json.dumps(old))


def test_a_run_written_before_steer_balance_existed_is_not_resumed_at_another_setting(tmp_path):
    """Its trainings drew frames as recorded: resuming it at today's default would mix two
    recipes in one table; at --steer-balance 0 it is the same plan."""
    from app.experiment import Plan, _same_plan

    _plan_written_without(tmp_path, "steer_balance")
    with pytest.raises(ValueError, match="steer_balance"):
        _same_plan(Plan(), tmp_path)
    _same_plan(Plan(steer_balance=0.0), tmp_path)
    assert json.loads((tmp_path / "plan.json").read_text())["steer_balance"] == 0.0


def test_a_run_written_before_the_crop_setting_existed_resumes_at_the_crop_it_trained_with(tmp_path):
    from app.experiment import Plan, _same_plan

    _plan_written_without(tmp_path, "crop_shift_x")
    with pytest.raises(ValueError, match="crop_shift_x"):
        _same_plan(Plan(crop_shift_x=0.0), tmp_path)
    _same_plan(Plan(), tmp_path)  # its trainings shifted sideways by 8 %, today's default
    assert json.loads((tmp_path / "plan.json").read_text())["crop_shift_x"] == 0.08


def test_a_crop_kept_from_shifting_sideways_is_said_in_the_table_and_checked_before_anything_runs():
    from app.experiment import Plan, summarize_table, table_markdown

    def sentence(plan):
        return table_markdown(summarize_table(plan, "floor3", ["floor1"], []))

    assert "the training crop not shifted sideways" in sentence(Plan(crop_shift_x=0.0))
    assert "shifted sideways by up to 4 %" in sentence(Plan(crop_shift_x=0.04))
    assert "sideways" not in sentence(Plan())
    with pytest.raises(ValueError, match="--crop-shift-x is a fraction of the width"):
        Plan(crop_shift_x=0.7)


def test_a_training_length_given_is_said_in_the_table():
    from app.experiment import Plan, summarize_table, table_markdown

    def sentence(plan):
        return table_markdown(summarize_table(plan, "floor3", ["floor1"], []))

    assert "8 epochs a training" in sentence(Plan(epochs=8))
    assert "epochs a training" not in sentence(Plan())  # the preset's, said by its name


def test_a_weighted_steering_is_said_in_the_table_checked_first_and_old_runs_resume_at_the_mse(tmp_path):
    from app.experiment import Plan, _same_plan, summarize_table, table_markdown

    md = table_markdown(summarize_table(Plan(steer_weight=4.0), "floor3", ["floor1"], []))
    assert "the steering's error counted 4 times the throttle's in the loss" in md
    assert "steering's error" not in table_markdown(summarize_table(Plan(), "floor3", ["floor1"], []))
    with pytest.raises(ValueError, match="--steer-weight is a weight in"):
        Plan(steer_weight=0.0)
    _plan_written_without(tmp_path, "steer_weight")  # its trainings: the plain MSE
    with pytest.raises(ValueError, match="steer_weight"):
        _same_plan(Plan(steer_weight=4.0), tmp_path)
    _same_plan(Plan(), tmp_path)
    assert json.loads((tmp_path / "plan.json").read_text())["steer_weight"] == 1.0


def test_another_collection_seed_collects_other_demonstrations_and_is_a_plan_of_its_own(tmp_path):
    """The same recipe collected again (--collect-seed 1): other starts and noise, so a table
    can be repeated on a second collection; the seed is said in the table, a run of one seed
    is not resumed with another, and runs from before the seed existed resume at 0."""
    from app.experiment import (
        COLLECT_SEED_STRIDE,
        Plan,
        _collect_steps,
        _same_plan,
        summarize_table,
        table_markdown,
    )
    from storage.datadir import DataDir
    from storage.reader import EpisodeReader

    def collect(seed: int) -> dict[str, tuple[str, int]]:
        """Each task's demonstration: its seed and frames."""
        plan = Plan(collect_seed=seed, dart_iterations=0, episodes=1, appearance="fixed", size=(64, 48))
        data = DataDir(tmp_path / f"data{seed}")
        [(name, fn)] = list(_collect_steps(plan, data.root, "floor3", tmp_path / f"out{seed}", None))
        assert name == "collect" and fn()["episodes"] == 4
        out = {}
        for e in data.catalog.episodes(deleted=False):
            with EpisodeReader(data.root / e.file) as r:
                out[e.task] = (r.meta.extra["seed"], e.frames)
        return out

    first, second = collect(0), collect(1)
    assert sorted(first) == sorted(second) and len(first) == 4
    for task in first:
        assert int(second[task][0]) == int(first[task][0]) + COLLECT_SEED_STRIDE
    assert [first[t][1] for t in first] != [second[t][1] for t in first]  # other drives

    said = table_markdown(summarize_table(Plan(collect_seed=1), "floor3", ["floor1"], []))
    assert "collection seed 1 (another collection of the same recipe)" in said
    assert "collection seed" not in table_markdown(summarize_table(Plan(), "floor3", ["floor1"], []))
    _plan_written_without(tmp_path, "collect_seed")  # a run collected before: seed 0
    with pytest.raises(ValueError, match="collect_seed"):
        _same_plan(Plan(collect_seed=1), tmp_path)
    _same_plan(Plan(), tmp_path)
    with pytest.raises(ValueError, match="--collect-seed must be 0 to 1000"):
        Plan(collect_seed=1001)
    bad = smil_here("experiment", "table2", "--collect-seed", "-1", "--data", str(tmp_path / "d"),
                    "--out", str(tmp_path / "o"), check=False)
    assert bad.returncode == 2 and "--collect-seed" in bad.stderr


def test_the_expert_door_rule_is_a_plan_of_its_own(tmp_path):
    """--doors shortest collects with the expert of before the square-door rule: said in the
    table, not resumed from a square-door run, and runs from before it existed resume as
    square (all of them collected so); an unknown rule is refused."""
    from app.experiment import Plan, _same_plan, summarize_table, table_markdown

    def said(plan):
        return table_markdown(summarize_table(plan, "floor3", ["floor1"], []))

    assert "doors the shortest way" in said(Plan(doors="shortest"))
    assert "doors" not in said(Plan())
    _plan_written_without(tmp_path, "doors")
    with pytest.raises(ValueError, match="doors"):
        _same_plan(Plan(doors="shortest"), tmp_path)
    _same_plan(Plan(), tmp_path)
    assert "doors square into a classroom and the shortest way out" in said(Plan(doors="square-in"))
    with pytest.raises(ValueError, match="--doors must be one of square, square-in, shortest"):
        Plan(doors="round")
    bad = smil_here("experiment", "table2", "--doors", "round", "--data", str(tmp_path / "d"),
                    "--out", str(tmp_path / "o"), check=False)
    assert bad.returncode == 2 and "--doors" in bad.stderr


def test_a_collection_without_dart_iterations_says_its_fixed_noise_in_the_table():
    from app.experiment import Plan, summarize_table, table_markdown

    def said(plan):
        return table_markdown(summarize_table(plan, "floor3", ["floor1"], []))

    fixed = "every demonstration driven with a fixed executed noise (σ 0.3 in steering, 0.1 in throttle)"
    assert fixed in said(Plan(dart_iterations=0, noise=(0.3, 0.1)))
    assert "fixed executed noise" not in said(Plan())


def test_the_table_so_far_holds_the_trainings_driven_and_says_it_is_not_whole():
    from app.experiment import Plan, table_markdown, table_so_far

    plan = Plan(variants=("smil", "plain"), train_seeds=2, tasks=("to_hallway",))
    trial = {"task": "to_hallway", "duration_s": 30.0, "floor": "floor1"}
    trials = [trial | {"variant": "smil", "train_seed": 0, "success": True},
              trial | {"variant": "smil", "train_seed": 0, "success": False}]
    table = table_so_far(plan, "floor3", ["floor1"], trials, planned=4)
    assert list(table["variants"]) == ["smil"] and table["trainings_driven"] == [1, 4]
    assert table["per_train_seed"] == {"smil": {"0": {"to_hallway": 0.5}}}  # no seed 1 of 0 %
    md = table_markdown(table)
    assert "So far 1 of 4 trainings trained and driven" in md and "training seeds: 1 for smil." in md
    trials += [t | {"variant": v, "train_seed": s} for v in ("smil", "plain") for s in (0, 1)
               for t in trials[:1] if (v, s) != ("smil", 0)]
    whole = table_so_far(plan, "floor3", ["floor1"], trials, planned=4)
    assert list(whole["variants"]) == ["smil", "plain"] and whole["trainings_driven"] == [4, 4]
    assert "So far" not in table_markdown(whole)


def test_the_table_says_per_task_whether_smil_meets_the_paper_and_leads_in_the_papers_order():
    from app.experiment import Plan, summarize_table, table_markdown

    def trials(variant, task, successes, n=50, floor="floor1"):
        return [{"variant": variant, "task": task, "train_seed": 0, "floor": floor,
                 "duration_s": 30.0, "success": i < successes} for i in range(n)]

    plan = Plan(variants=("smil", "multihead", "plain"), tasks=("to_classroom", "to_hallway"))
    rows = (trials("smil", "to_classroom", 48) + trials("multihead", "to_classroom", 30)
            + trials("plain", "to_classroom", 5)  # 96 > 60 > 10 %, intervals apart
            + trials("smil", "to_hallway", 31) + trials("multihead", "to_hallway", 31)
            + trials("plain", "to_hallway", 0))  # smil 62 %: above the paper's 60, level with multihead
    table = summarize_table(plan, "floor3", ["floor1"], rows)
    assert table["goal"] == {
        "to_classroom": {"smil_at_paper": True, "smil_at_paper_lower_end": True,
                         "ordered": True, "ordered_apart": True},
        "to_hallway": {"smil_at_paper": True, "smil_at_paper_lower_end": False,
                       "ordered": False, "ordered_apart": False}}
    md = table_markdown(table)
    assert ("- to_classroom: smil 96 % against the paper's 70 %: at or above it, the interval's "
            "lower end too; smil 96 / multihead 60 / plain 10 %: in that order, the intervals apart") in md
    assert "- to_hallway: smil 62 % against the paper's 60 %: at or above it, the interval's lower end" in md
    assert "smil 62 / multihead 62 / plain 0 %: not in that order" in md
    assert "| floor1 | multihead | 60 | 62 |" in md  # the per-floor rates
    alone = summarize_table(Plan(variants=("plain",)), "floor3", ["floor1"], trials("plain", "to_hallway", 1))
    assert alone["goal"] == {} and "Against the paper" not in table_markdown(alone)


def test_the_published_recipe_is_the_plan_of_the_published_table():
    import dataclasses
    from pathlib import Path

    from app.cli import build_parser
    from app.commands.experiment_cmd import plan_of
    from app.experiment import BEFORE_THEY_EXISTED, Plan

    def plan(*flags):
        return plan_of(build_parser().parse_args(["experiment", "table2", *flags,
                                                  "--data", "D", "--out", "O"]))

    def same_plan(recipe, table: dict) -> None:
        """The recipe's plan is the table's; fields added since are at what that run did."""
        mine = json.loads(json.dumps(dataclasses.asdict(recipe)))
        newer = {k: mine.pop(k) for k in set(mine) - set(table["plan"])}
        assert mine == table["plan"]
        assert newer == {k: BEFORE_THEY_EXISTED[k] for k in newer}

    published = json.loads((Path(__file__).parents[2] / "docs/results/table2-paper.json").read_text())
    same_plan(plan("--recipe", "published", "--variants", "smil,multihead,plain"), published)
    assert plan() == Plan()  # no flag: the plan's own defaults
    beside = plan("--recipe", "published", "--members", "1", "--clutter", "fixed")
    assert (beside.members, beside.clutter, beside.episodes) == (1, "fixed", 16)  # a flag wins
    assert plan("--dagger-iterations", "1", "--json").dagger_iterations == 1
    # the one-network recipe is the plan of its published table, given that table's floors
    one = json.loads((Path(__file__).parents[2] /
                      "docs/results/table2-generated-members1-ema/table2.json").read_text())
    recipe = plan("--recipe", "one-network", "--protocol", "generated", "--train-floors",
                  "generated:0-15", "--task-weights", "to_classroom=2,to_hallway=2",
                  "--variants", "smil,multihead,plain")
    same_plan(recipe, one)
    # and, given the paper protocol, of the paper protocol's one-network table
    paper = json.loads((Path(__file__).parents[2] /
                        "docs/results/table2-paper-members1-ema/table2.json").read_text())
    same_plan(plan("--recipe", "one-network", "--protocol", "paper", "--variants", "smil,multihead,plain"),
              paper)


def test_the_table_says_how_many_training_seeds_each_variant_it_holds_had():
    from app.experiment import Plan, summarize_table, table_markdown

    def said(plan):
        return table_markdown(summarize_table(plan, "floor3", ["floor1"], []))

    alone = said(Plan(variants=("smil",), train_seeds=3))
    assert "training seeds: 3 for smil." in alone and "multihead" not in alone
    assert "training seeds: 2 for smil and plain; 1 for no_aug and no_env." in said(
        Plan(variants=("smil", "plain", "no_aug", "no_env"), train_seeds=2))
    # one seed for all: one group, not the headline's and the ablations' apart
    assert "training seeds: 1 for smil, plain and no_aug." in said(
        Plan(variants=("smil", "plain", "no_aug"), train_seeds=1))


def test_the_demonstrations_looks_and_starts_are_said_in_the_table_where_not_the_defaults():
    from app.experiment import Plan, summarize_table, table_markdown

    def said(plan):
        return table_markdown(summarize_table(plan, "floor3", ["floor1"], []))

    assert "every material of the training floors recoloured and repatterned" in said(Plan(appearance="wide"))
    assert "the training floors' own looks" in said(Plan(appearance="fixed"))
    assert "recoloured" not in said(Plan()) and "own looks" not in said(Plan())
    several = said(Plan(appearance="random,any"))  # each look said as it is said alone
    assert ("random: a look with a third of the training floors' materials recoloured; any: a "
            "look with every material of the training floors recoloured (from the whole colour "
            "range)") in several
    # and what the variants' trainings mirror, where it is not the trainer's default
    from sim.tasks import TASKS

    assert "every task's training images mirrored" in said(Plan(flip_tasks=TASKS))
    assert "no training image mirrored" in said(Plan(flip_tasks=()))
    assert "the training images of to_hallway mirrored" in said(Plan(flip_tasks=("to_hallway",)))
    assert "mirrored" not in said(Plan())
    # and where the goal tasks' demonstrations started, where not at Table I's starts
    assert "to_classroom's driving past a side opening" in said(Plan(starts="passing"))
    assert "(by the seed's parity)" in said(Plan(starts="mixed"))
    assert "demonstrations started" not in said(Plan())
    assert "saved as its weights' moving average (decay 0.998 a step)" in said(Plan(ema=0.998))
    assert "moving average" not in said(Plan())
    with pytest.raises(ValueError, match="fixed, random, wide, any"):
        Plan(appearance="sometimes")


def test_a_weighted_task_gets_more_demonstrations_in_every_dart_iteration_and_more_dagger_runs(tmp_path):
    from app.experiment import Plan, dart_split, summarize_table, table_markdown

    plan = Plan(episodes=3, dart_iterations=2, dagger_runs=2, task_weights={"to_hallway": 2})
    others = {"traverse_hallway", "traverse_classroom", "to_classroom"}
    assert [{t: n for t, n in k.items() if t in others} for k in dart_split(plan)] == \
        [dict.fromkeys(others, 2), dict.fromkeys(others, 1)]  # 3 a task: 2, then 1
    assert [k["to_hallway"] for k in dart_split(plan)] == [3, 3]  # 6 over the two
    assert plan.dagger_runs_of("to_hallway") == 4 and plan.dagger_runs_of("to_classroom") == 2
    assert [k["to_hallway"] for k in dart_split(Plan(episodes=3, dart_iterations=2))] == [2, 1]
    md = table_markdown(summarize_table(plan, "floor3", ["floor1"], []))
    assert "demonstrations and HG-DAgger runs weighted to_hallway × 2" in md
    for weights, words in (({"fly": 2}, "fly=2"), ({"to_hallway": 0}, "to_hallway=0"),
                           ({"to_hallway": 11}, "1 to 10")):
        with pytest.raises(ValueError, match=words):
            Plan(task_weights=weights)
    bad = smil_here("experiment", "table2", "--task-weights", "to_hallway", "--data", str(tmp_path / "d"),
                    "--out", str(tmp_path / "o"), check=False)
    assert bad.returncode == 2 and "expected TASK=N" in bad.stderr



# one fixed-noise collection a look, the least that shows each look collected apart,
# pooled, and resumed (HG-DAgger's steps of a look are named as its collection's); the
# variants' network another than the preset's (an ensemble, an input size, a backbone)
LOOKS = ["--variants", "smil", "--train-seeds", "1", "--trials", "1", "--episodes", "1",
         "--members", "2", "--input-size", "48x36", "--backbone", "lite", "--dart-iterations", "0",
         "--epochs", "1", "--tasks", "to_hallway", "--size", "64x48", "--appearance", "fixed,wide"]


def test_several_looks_are_collected_apart_then_pooled_for_every_variant(tmp_path, monkeypatch):
    from app.experiment import Plan, _collect_steps, run_table2
    from storage.datadir import DataDir
    from storage.reader import EpisodeReader
    from trainer.checkpoint import load_checkpoint

    data, out = tmp_path / "data", tmp_path / "out"
    p = smil("experiment", "table2", *LOOKS, "--data", str(data), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert sorted(f.stem for f in (out / "steps").iterdir()) == [
        "collect-fixed", "collect-wide", "eval-smil-0-lite-48x36-x2-floor1", "pool",
        "train-smil-0-lite-48x36-x2"]
    config = load_checkpoint(out / "checkpoints" / "smil-0-lite-48x36-x2.safetensors").config
    assert (config.members, config.input_size, config.backbone) == (2, (48, 36), "lite")
    kept = {}
    for look in ("fixed", "wide"):  # each look a collection of its own
        folder = DataDir(data / look)
        kept[look] = {e.id for e in folder.catalog.episodes(deleted=False)}
        assert len(kept[look]) == 4  # a demonstration a task
        for e in folder.catalog.episodes():
            with EpisodeReader(folder.root / e.file) as r:
                assert r.meta.extra["appearance"] == look
    assert {e.id for e in DataDir(data).catalog.episodes(deleted=False)} == kept["fixed"] | kept["wide"]
    table = json.loads((out / "table2.json").read_text())
    assert [c.get("appearance") for c in table["collection"]] == ["fixed", "wide", None]
    assert table["collection"][-1] == {"pooled": ["fixed", "wide"], "episodes": 8, "set_aside": 0,
                                       "skipped": []}
    md = (out / "table2.md").read_text()
    assert "made once in each look of fixed, wide" in md
    assert "each training an ensemble of 2 networks" in md and "the networks' input 48 × 36" in md
    assert "the lite backbone" in md

    # stopped while the wide look was collected: that attempt is set aside in its folder,
    # collected again, and the pool follows; the fixed look's step stands
    (out / "steps" / "collect-wide.json").unlink()
    (out / "steps" / "pool.json").unlink()
    again = smil("experiment", "table2", *LOOKS, "--data", str(data), "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "table2: 4 episodes of an unfinished collection set aside" in again.stderr
    spent = again.stderr.split("this run spent")[1].split(";")[0].split(";")[0]
    assert spent.startswith(" collect") and "pool" in spent and "train" not in spent
    wide = {e.id for e in DataDir(data / "wide").catalog.episodes(deleted=False)}
    assert len(wide) == 4 and not wide & kept["wide"]
    pooled = DataDir(data).catalog
    assert {e.id for e in pooled.episodes(deleted=False)} == kept["fixed"] | wide
    assert all(pooled.episode(e).deleted for e in kept["wide"])  # restorable, never trained on

    # with HG-DAgger, each look's iterations are steps of its own, read back by their names
    names = [n for n, _ in _collect_steps(Plan(appearance="random,wide", dart_iterations=2,
                                               dagger_iterations=2), data, "floor3", out, None)]
    assert names == ["collect-random-0", "collect-random-1", "dagger-random-1", "dagger-random-2",
                     "collect-wide-0", "collect-wide-1", "dagger-wide-1", "dagger-wide-2", "pool"]
    with pytest.raises(ValueError, match="twice"):
        Plan(appearance="wide,wide")
    monkeypatch.setenv("SMIL_DATABASE_URL", "sqlite:///" + str(tmp_path / "shared.db"))
    with pytest.raises(ValueError, match="a catalog per collection"):
        run_table2(Plan(appearance="random,wide"), data, tmp_path / "other")


@pytest.mark.parametrize("protocol", ["paper", "generated"])
def test_the_published_tables_can_be_checked_by_a_program(protocol):
    """docs/results/table2-PROTOCOL.json in the format of docs/architecture.md: every cell's
    rate is its trials' share, inside its interval, and the paper's numbers sit beside it."""
    from pathlib import Path

    from app.experiment import PAPER, goal_check
    from sim.tasks import TASKS
    from sim.trials import wilson

    path = Path(__file__).parents[2] / f"docs/results/table2-{protocol}.json"
    table = json.loads(path.read_text())
    assert table["protocol"] == protocol and table["test_floors"]
    assert table["goal"] == goal_check(table["variants"])  # what it says of the goal is its cells'
    assert "floor1" in table["test_floors"]  # the floor the paper tested on, never trained on
    for variant, cells in table["variants"].items():
        assert list(cells) == list(TASKS) and table["paper"][variant] == dict(zip(TASKS, PAPER[variant]))
        for task, c in cells.items():
            assert c["trials"] == table["trials_per_floor"] * len(table["test_floors"]) * len(
                table["per_train_seed"][variant])
            successes = round(c["rate"] * c["trials"])
            assert list(wilson(successes, c["trials"])) == pytest.approx(c["ci95"], abs=1e-4)
            per_floor = [table["per_floor"][f][variant][task] for f in table["test_floors"]]
            assert sum(round(p["rate"] * p["trials"]) for p in per_floor) == successes
