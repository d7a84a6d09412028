"""supple.validate, supple.run and supple.main: the command's checks and runs from Python,
and a Python estimator named by a staged file and by the command line."""

import json
import os
import subprocess
import sys

import pytest

import supple
from conftest import ASSEMBLY_FLAGS, HERE, REPO


def test_validate_returns_the_plan():
    plan = supple.validate(REPO / "pipelines/signals.ron")
    assert plan["kind"] == "pipeline" and plan["name"] == "signals"
    assert plan["nodes"] and all(isinstance(p, str) for p in plan["nodes"].values())
    assert any("->" in link for link in plan["links"])
    staged = supple.validate(REPO / "pipelines/assembly/ci.ron")
    assert staged["kind"] == "stages" and staged["stages"] == ["demos", "fit", "reproduce", "report"]


def test_validate_raises_with_the_positioned_message():
    with pytest.raises(supple.PipelineError) as e:
        supple.validate(REPO / "framework/runtime/tests/bad/many.ron")
    assert "many.ron:7:23: unknown plugin `nope`" in str(e.value)
    assert "4 errors found" in str(e.value)
    with pytest.raises(supple.PipelineError, match="cannot read the pipeline file"):
        supple.validate(REPO / "pipelines/does-not-exist.ron")
    with pytest.raises(supple.InputError, match="expected node.param=value"):
        supple.validate(REPO / "pipelines/signals.ron", set={"push": "1"})


def test_run_returns_the_statistics_and_the_folder(tmp_path):
    result = supple.run(REPO / "pipelines/signals.ron", set={"clock.duration_s": 1.0}, out=tmp_path / "signals")
    assert result["out"] == str(tmp_path / "signals")
    assert result["stats"]["ticks"] == 1000
    assert (tmp_path / "signals" / "signals.mcap").exists()


STAGED = """
Stages(
    name: "py_estimator",
    seed: 1,
    stages: [
        Runs(
            name: "demos",
            pipeline: "{record}",
            sweep: [
                ("scene.situation", ["Leg(0)", "Leg(1)", "Leg(2)", "Leg(3)"]),
                ("scene.scene", ["(place_corner: Some(0))", "(place_corner: Some(1))"]),
            ],
        ),
        Job(
            name: "fit",
            job: "tpgmm-fit",
            params: (
                demos: (stage: "demos", file: "demo.mcap"),
                components: 5,
                frames: 2,
                wrench_topic: "/load/spring",
                frame_topics: ["/scene/leg"],
                truth_topic: Some("/scene/truth"),
                sample_hz: Some(50.0),
                max_frame_age_s: Some(0.1),
                estimators: [("wls-higham", "()"), ("py:lab_estimators:wls", "(ridge: 0.0)")],
            ),
        ),
    ],
)
"""


def test_a_python_estimator_used_by_a_staged_file(tmp_path):
    staged = tmp_path / "staged.ron"
    staged.write_text(STAGED.replace("{record}", str(REPO / "pipelines/assembly/record.ron")))
    assert supple.validate(staged)["stages"] == ["demos", "fit"]
    result = supple.run(staged, out=tmp_path / "run")
    fit = json.loads((tmp_path / "run" / "fit" / "fit.json").read_text())
    ours, builtin = fit["estimators"]["py:lab_estimators:wls"], fit["estimators"]["wls-higham"]
    assert ours["model"] == "model-py_lab_estimators_wls.ron"
    assert (tmp_path / "run" / "fit" / ours["model"]).exists()
    for k, k_ref in zip(ours["stiffness"], builtin["stiffness"]):
        assert max(abs(a - b) for a, b in zip(k, k_ref)) < 1e-6 * max(abs(b) for b in k_ref)
    assert ours["made_by"]["source"]["Python"]["callable"] == "lab_estimators:wls"
    assert result["stats"]


def test_the_command_from_python_knows_py_estimators_and_the_binary_says_where_they_run(supple_cmd, assembly_demos, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), *sys.path]))
    args = ["fit", "--demos", *assembly_demos, "--components", "5", *ASSEMBLY_FLAGS, "--estimator", "py:lab_estimators:wls"]
    r = subprocess.run([sys.executable, "-m", "supple", *args, "--out", str(tmp_path / "m.ron")], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout.splitlines()[-1])["estimator"] == "py:lab_estimators:wls"
    assert supple.load_model(tmp_path / "m.ron").stiffness.shape == (5, 3, 3)
    # by path, from the command in Python
    by_path = f"py:{HERE / 'lab_estimators.py'}:wls"
    r = subprocess.run([sys.executable, "-m", "supple", *args[:-1], by_path, "--out", str(tmp_path / "p.ron")], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr
    # a refusal by the contract, from the command in Python: exit 1 with the estimator named
    r = subprocess.run([sys.executable, "-m", "supple", *args[:-1], "py:lab_estimators:negative", "--out", str(tmp_path / "n.ron")],
                       capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 1 and "estimator `py:lab_estimators:negative` (Python lab_estimators:negative), component 0" in r.stderr, r.stderr
    assert not (tmp_path / "n.ron").exists()
    # the Rust binary has no Python: it says where the estimator runs
    r = subprocess.run([supple_cmd, *args, "--out", str(tmp_path / "b.ron")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "install the Python package (`pip install ./python`)" in r.stderr, r.stderr


def test_ctrl_c_is_pythons_again_after_a_run(tmp_path):
    """A run takes SIGINT for its clean stop while it runs and gives it back: afterwards
    Ctrl-C raises KeyboardInterrupt (twice: the process is not ended), and the next run
    is not stopped by it."""
    script = f"""
import os, signal, supple, time
for k in range(2):
    supple.run({str(REPO / "pipelines/signals.ron")!r}, set={{"clock.duration_s": 0.5}}, out={str(tmp_path)!r} + f"/run{{k}}")
    for _ in range(2):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
            print("no KeyboardInterrupt", flush=True)
        except KeyboardInterrupt:
            print("KeyboardInterrupt", flush=True)
print(supple.run({str(REPO / "pipelines/signals.ron")!r}, set={{"clock.duration_s": 0.5}}, out={str(tmp_path)!r} + "/last")["stats"]["ticks"])
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert r.returncode == 0, r.stdout + r.stderr
    # (the pipeline's printer and the command print on stdout too)
    said = [l for l in r.stdout.splitlines() if "KeyboardInterrupt" in l]
    assert said == ["KeyboardInterrupt"] * 4, r.stdout + r.stderr
    assert r.stdout.splitlines()[-1] == "500", r.stdout
    assert "stopping at the end of this tick" not in r.stderr, r.stderr
