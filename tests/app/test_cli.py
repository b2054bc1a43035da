"""The `smil` command as a user runs it: outputs, JSON on stdout only, exit code 2."""

import json

import numpy as np
import pytest
from PIL import Image

from sim.mapfile import load_map
from sim.topdown import FAILED_COLOR, REACHED_COLOR, draw_topdown
from tests.cli import smil, smil_here


def test_sim_render_writes_a_png_of_the_requested_size(tmp_path):
    out = tmp_path / "view.png"
    smil("sim", "render", "--map", "floor3", "--task", "to_classroom", "--seed", "1",
         "--out", str(out), "--size", "160x120")
    assert Image.open(out).size == (160, 120)
    # the others in this process: the same command, without importing the app again
    top = tmp_path / "map.png"
    smil_here("sim", "render", "--map", "floor1", "--task", "to_hallway", "--view", "topdown",
              "--out", str(top))
    assert Image.open(top).size[0] > 500
    moved = tmp_path / "moved.png"  # the same floor with collection's arrangement 3 of its clutter
    smil_here("sim", "render", "--map", "floor1", "--task", "to_hallway", "--view", "topdown",
              "--clutter", "3", "--out", str(moved))
    a, b = Image.open(top), Image.open(moved)
    assert a.size == b.size and a.tobytes() != b.tobytes()
    full = tmp_path / "full.png"  # the closed doors and the classrooms' furniture moved too
    smil_here("sim", "render", "--map", "floor1", "--task", "to_hallway", "--view", "topdown",
              "--clutter", "3", "--clutter-kind", "full", "--out", str(full))
    doors = tmp_path / "doors.png"  # the closed doors moved, the furniture where it stood
    smil_here("sim", "render", "--map", "floor1", "--task", "to_hallway", "--view", "topdown",
              "--clutter", "3", "--clutter-kind", "doors", "--out", str(doors))
    assert len({Image.open(p).tobytes() for p in (top, moved, full, doors)}) == 4


def test_sim_expert_json_is_the_only_thing_on_stdout(tmp_path):
    p = smil("sim", "expert", "--map", "floor1", "--task", "to_classroom", "--trials", "3",
             "--seed", "2", "--json", "--trace", str(tmp_path / "trace"))
    doc = json.loads(p.stdout)
    s = doc["tasks"]["to_classroom"]
    assert set(s) >= {"trials", "success_rate", "mean_duration_s", "std_duration_s"}
    assert s["trials"] == 3 and s["success_rate"] == 1.0
    # --trace: the expert's paths drawn on the floor, all three reached (green, no red)
    trace = np.asarray(Image.open(tmp_path / "trace" / "expert-floor1-to_classroom.png").convert("RGB"))
    drawn = {tuple(int(v) for v in c) for c in trace.reshape(-1, 3)}
    assert trace.shape == np.asarray(draw_topdown(load_map("floor1")).convert("RGB")).shape
    assert tuple(REACHED_COLOR) in drawn and tuple(FAILED_COLOR) not in drawn
    # among a collection's arrangement (a pillar added to each classroom): another floor, drawn so
    smil("sim", "expert", "--map", "floor1", "--task", "to_classroom", "--trials", "3", "--seed", "2",
         "--clutter", "3", "--clutter-kind", "pillars", "--trace", str(tmp_path / "arranged"))
    arranged = np.asarray(Image.open(tmp_path / "arranged" / "expert-floor1-to_classroom.png").convert("RGB"))
    assert arranged.shape == trace.shape and (arranged != trace).any()


def test_sim_expert_takes_doors_by_the_rule_asked():
    def to_hallway(*doors):
        doc = json.loads(smil_here("sim", "expert", "--map", "floor3", "--task", "to_hallway",
                                   "--trials", "4", "--json", *doors).stdout)
        return doc["doors"], doc["tasks"]["to_hallway"]

    (square, s), (shortest, c) = to_hallway(), to_hallway("--doors", "shortest")
    assert (square, shortest) == ("square", "shortest")
    assert s["success_rate"] == c["success_rate"] == 1.0
    # the shortest way out cuts the door's corner where square turns onto its axis first
    assert c["mean_duration_s"] < s["mean_duration_s"]
    bad = smil_here("sim", "expert", "--map", "floor3", "--task", "to_hallway", "--trials", "1",
                    "--doors", "round", check=False)
    assert bad.returncode == 2 and "--doors" in bad.stderr


def test_bad_map_file_exits_2_with_the_path_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "smil-map/1", "name": "x", "wall_height": 2.6,
                               "materials": {"w": {"color": [1, 2, 3], "pattern": "zigzag"}},
                               "walls": [], "regions": [], "obstacles": [], "starts": {}}))
    p = smil("sim", "render", "--map", str(bad), "--task", "to_classroom", "--out",
             str(tmp_path / "x.png"), check=False)
    assert p.returncode == 2
    assert f"{bad}: $.materials.w.pattern: unknown pattern 'zigzag'" in p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("args,words", [
    (["sim", "expert", "--map", "floor3", "--task", "fly", "--trials", "1"], "invalid choice"),
    (["sim", "expert", "--map", "floor3", "--task", "to_hallway", "--trials", "0"], "positive"),
    (["sim", "render", "--map", "floor9", "--task", "to_hallway", "--out", "x.png"], "no such map"),
])
def test_bad_arguments_exit_2_naming_the_value(args, words):
    p = smil_here(*args, check=False)
    assert p.returncode == 2 and words in p.stderr and "Traceback" not in p.stderr


def test_sim_demo_drives_every_task(tmp_path):
    p = smil("sim", "demo", "--map", "floor3", "--out", str(tmp_path))
    assert p.stdout.count("success") == 4
    assert (tmp_path / "to_classroom_map.png").exists()


def test_bench_reports_ratios_against_a_baseline():
    p = smil("bench", "--json", "--only", "sim.step")
    results = json.loads(p.stdout)["results"]
    assert {r["name"] for r in results} == {"sim.step vec16 (no render)", "sim.step vec16 (render 160x120)"}
    for r in results:
        assert r["value"] > 0 and r["baseline"] > 0 and r["ratio"] > 0 and r["baseline_name"]


def test_train_takes_the_flip_colour_size_and_ensemble_settings_into_the_checkpoint(tmp_path):
    from storage.datadir import DataDir
    from tests.storage.helpers import TASKS, record
    from trainer.checkpoint import load_checkpoint
    from trainer.evaluate import policy_view
    from trainer.runtime import PolicyRuntime

    data = tmp_path / "data"
    for task in TASKS:  # a short episode of each task (what is recorded is not the point here)
        record(DataDir(data), n=30, task=task)
    smil("train", "--data", str(data), "--max-steps", "1", "--flip-tasks", "all", "--no-colour",
         "--members", "2", "--seed", "1", "--steer-weight", "4", "--out", str(tmp_path / "a.ckpt"))
    smil("train", "--data", str(data), "--max-steps", "1", "--flip-tasks", "none",
         "--input-size", "48x36", "--backbone", "lite", "--out", str(tmp_path / "b.ckpt"))
    a, b = (load_checkpoint(tmp_path / n) for n in ("a.ckpt", "b.ckpt"))
    assert len(a.config.flip_tasks) == 4 and a.config.channel_shuffle == a.config.channel_gain == 0.0
    assert a.metrics["member_seeds"] == [2, 3]  # an ensemble of two, seed 1: seeds 2 and 3
    assert b.config.flip_tasks == () and b.config.channel_shuffle > 0 and b.config.channel_gain > 0
    assert a.config.input_size == (80, 60) and b.config.input_size == (48, 36)  # the preset's, the asked
    assert (a.config.backbone, b.config.backbone) == ("compact", "lite")
    assert (a.config.steer_weight, b.config.steer_weight) == (4.0, 1.0)  # the asked, the paper's MSE
    rt = PolicyRuntime.load(tmp_path / "b.ckpt")  # drives from a camera frame of any size
    assert (rt.width, rt.height) == (48, 36)
    assert -1 <= rt.act(0, rgb=np.zeros((120, 160, 3), np.uint8)).steering <= 1
    # evaluation renders the camera the demonstrations were recorded at (the checkpoint
    # knows it: 64 x 48 here; --camera says another), or twice the input where that camera
    # is an exact multiple of it
    assert b.metrics["cameras"] == [[64, 48]]
    assert policy_view(rt)[0] == (64, 48) and policy_view(rt, (48, 36))[0] == (48, 36)
    run = smil("eval", "--checkpoint", str(tmp_path / "b.ckpt"), "--map", "floor1", "--trials", "1",
               "--tasks", "traverse_hallway", "--json", "--camera", "192x144",
               "--trace", str(tmp_path / "trace"), "--mirror-tasks", "traverse_hallway",
               "--materials-of", "floor3")
    shown = json.loads(run.stdout)
    assert shown["mirror_tasks"] == ["traverse_hallway"]
    assert shown["materials_of"] == {"map": "floor3", "kept": {  # floor 3 names none of these
        "floor1": ["pillar", "cabinet", "person_green", "person_yellow"]}}
    assert shown["camera"] == [192, 144] and shown["rendered"] == [96, 72]
    assert shown["input"] == [48, 36]
    assert shown["tasks"]["traverse_hallway"]["trials"] == 1
    trace = Image.open(tmp_path / "trace" / "trace-floor1-traverse_hallway.png")  # --trace: its path
    assert trace.size == draw_topdown(load_map("floor1")).size
    bad = smil_here("eval", "--checkpoint", str(tmp_path / "b.ckpt"), "--map", "floor1",
                    "--trials", "1", "--materials-of", "floor3:desk,pillar", check=False)
    assert bad.returncode == 2 and "pillar: not a material of both floor1 and floor3" in bad.stderr
    # what cannot be trained is said before anything is
    for args, words in ((("--input-size", "8x8"), ["input size must be 16 to 1024"]),
                        (("--flip-tasks", "fly"), ["unknown task", "fly"]),
                        (("--backbone", "tiny"), ["invalid choice", "tiny"]),
                        (("--members", "2", "--nproc", "2"), ["leave out --nproc"])):
        bad = smil_here("train", "--data", str(data), *args, "--out", str(tmp_path / "c"), check=False)
        assert bad.returncode == 2 and all(w in bad.stderr for w in words), bad.stderr


def test_our_errors_are_one_line_and_a_bug_keeps_its_traceback(monkeypatch, capsys):
    """The command line turns the project's errors (SmilError) into exit 2 with one line;
    any other exception, a ValueError included, is a bug and is not hidden."""
    from app import cli
    from app.commands import bench_cmd
    from errors import SmilError

    def refuse(_args):
        raise SmilError("the floor is lava")

    def bug(_args):
        raise ValueError("a bug")

    monkeypatch.setattr(bench_cmd, "run", refuse)
    assert cli.main(["bench"]) == 2
    assert capsys.readouterr().err == "smil: error: the floor is lava\n"
    monkeypatch.setattr(bench_cmd, "run", bug)
    with pytest.raises(ValueError, match="a bug"):
        cli.main(["bench"])
