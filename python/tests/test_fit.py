"""supple.fit and supple.Model: the command's fit from arrays and files, byte for byte
the command's model; every array shape; every refusal; Python estimators."""

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import supple
from conftest import ASSEMBLY, ASSEMBLY_FLAGS, HERE, REPO, write_csv


def command_fit(supple_cmd, args, out):
    r = subprocess.run([supple_cmd, "fit", *args, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_the_same_model_from_python_and_from_the_command_byte_for_byte(pbdlib, supple_cmd, tmp_path):
    files = write_csv(pbdlib, tmp_path / "csv")
    options = ["--components", "3", "--frames", "2", "--init", "time", "--reg", "1e-4"]
    summary = command_fit(supple_cmd, ["--demos", *files, *options, "--json", str(tmp_path / "cmd.json")], tmp_path / "cmd.ron")
    from_arrays = supple.fit(pbdlib, 3, init="time", reg=1e-4)
    from_files = supple.fit(files, 3, frames=2, init="time", reg=1e-4)
    for name, model in [("arrays", from_arrays), ("files", from_files)]:
        model.save(tmp_path / f"{name}.ron")
        model.save(tmp_path / f"{name}.json")
        assert (tmp_path / f"{name}.ron").read_bytes() == (tmp_path / "cmd.ron").read_bytes(), name
        assert (tmp_path / f"{name}.json").read_bytes() == (tmp_path / "cmd.json").read_bytes(), name
    # the summary has the command's fields and figures (the timings aside)
    timing = {"em_seconds", "load_seconds", "load_bytes"}
    assert set(from_files.summary) == set(summary)
    assert {k: v for k, v in from_files.summary.items() if k not in timing} == {k: v for k, v in summary.items() if k not in timing}


def test_kmeans_restarts_and_an_estimator_match_the_command_on_the_main_jobs_demonstrations(assembly_demos, supple_cmd, tmp_path):
    command_fit(supple_cmd, ["--demos", *assembly_demos, "--components", "5", "--restarts", "2", "--estimator", "wls-higham", *ASSEMBLY_FLAGS],
                tmp_path / "cmd.ron")
    model = supple.fit(assembly_demos, 5, restarts=2, estimator="wls-higham", **ASSEMBLY)
    model.save(tmp_path / "py.ron")
    assert (tmp_path / "py.ron").read_bytes() == (tmp_path / "cmd.ron").read_bytes()
    assert model.stiffness.shape == (5, 3, 3)
    assert model.summary["made_by"]["source"] == "BuiltIn"


def test_models_round_trip_in_both_formats_and_the_command_reads_them(pbdlib, supple_cmd, tmp_path):
    model = supple.fit(pbdlib, 3, init="time", reg=1e-4)
    for name in ["m.ron", "m.json"]:
        model.save(tmp_path / "sub" / name)  # the folder is made
        back = supple.load_model(tmp_path / "sub" / name)
        np.testing.assert_array_equal(back.priors, model.priors)
        np.testing.assert_array_equal(back.centers, model.centers)
        np.testing.assert_array_equal(back.covariances, model.covariances)
        assert back.summary is None and back.variables == model.variables
    frames = tmp_path / "frames.csv"
    write_csv(pbdlib[1:2], tmp_path / "one")
    os.replace(tmp_path / "one" / "demo1.csv", frames)
    r = subprocess.run([supple_cmd, "retrieve", "--model", str(tmp_path / "sub" / "m.ron"), "--frames", str(frames), "--input", "xi_0",
                        "--out", str(tmp_path / "traj.csv")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    traj = np.loadtxt(tmp_path / "traj.csv", delimiter=",", skiprows=1)
    mean, cov = model.gmr(pbdlib[1]["A"], pbdlib[1]["b"], inputs=["xi_0"]).predict(pbdlib[1]["t"][:, None])
    np.testing.assert_allclose(traj[:, 1:3], mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj[:, 3], cov[:, 0, 0], rtol=0, atol=1e-12)


def test_every_shape_of_frames_gives_the_same_model(pbdlib):
    constant = supple.fit(pbdlib, 3, init="time", reg=1e-4)
    per_step = [dict(d, A=np.broadcast_to(d["A"], (200, 2, 3, 3)), b=np.broadcast_to(d["b"], (200, 2, 3))) for d in pbdlib]
    as_objects = [supple.Demo(d["t"].tolist(), d["xi"].tolist(), d["A"].tolist(), d["b"].tolist()) for d in pbdlib]
    for other in [supple.fit(per_step, 3, init="time", reg=1e-4), supple.fit(as_objects, 3, init="time", reg=1e-4)]:
        np.testing.assert_array_equal(other.centers, constant.centers)
        np.testing.assert_array_equal(other.covariances, constant.covariances)
    # non-contiguous and integer arrays are taken as float64
    strided = [dict(d, xi=np.asfortranarray(d["xi"])) for d in pbdlib]
    np.testing.assert_array_equal(supple.fit(strided, 3, init="time", reg=1e-4).centers, constant.centers)
    assert constant.centers.shape == (3, 2, 3) and constant.covariances.shape == (3, 2, 3, 3) and constant.priors.shape == (3,)


def test_components_by_range_and_selection(pbdlib):
    by_bic = supple.fit(pbdlib, range(2, 5), init="time", reg=1e-4)
    assert by_bic.summary["selected_by"] == "bic"
    assert [c["components"] for c in by_bic.summary["bic_by_components"]] == [2, 3, 4]
    by_cv = supple.fit(pbdlib, (2, 3), select="cv", init="time", reg=1e-4)
    assert [c["components"] for c in by_cv.summary["cv_by_components"]] == [2, 3]
    assert supple.fit(pbdlib, "2..3", init="time", reg=1e-4).components in (2, 3)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: dict(d, xi=d["xi"][:, 0]), "demos[0].xi: expected shape (N, D), got [200]"),
        (lambda d: dict(d, t=d["t"][:-1]), "demos[0].t: expected shape (N,) with N = 200"),
        (lambda d: dict(d, A=d["A"][:, :2, :2]), "demos[0].A: expected shape (P, D, D) = (P, 3, 3)"),
        (lambda d: dict(d, b=d["b"][:1]), "demos[0].b: expected shape (P, D) = (2, 3)"),
        (lambda d: dict(d, b=np.zeros((200, 2, 3))), "demos[0].b: expected shape (P, D) = (2, 3), as A is constant"),
        (lambda d: {k: v for k, v in d.items() if k != "A"}, "demos[0]: no `A`; expected t, xi, A and b"),
        (lambda d: dict(d, xi=np.where(np.arange(600).reshape(200, 3) == 301, np.nan, d["xi"])), "demos[0].xi[100, 1]: NaN is not a finite number; expected finite values"),
        (lambda d: dict(d, xi=d["xi"].astype(str).astype(object) + "x"), "demos[0].xi: expected an array of numbers"),
        (lambda d: dict(d, A=np.zeros((2, 3, 3))), "demos[0] (demo1), step 0, `A0_*`: the A of frame 0 is singular"),
    ],
)
def test_refusals_of_demonstrations_say_where_and_what_was_expected(pbdlib, edit, message):
    with pytest.raises(supple.InputError) as e:
        supple.fit([edit(pbdlib[0]), *pbdlib[1:]], 3, init="time")
    assert message in str(e.value)


def test_refusals_of_options(pbdlib, tmp_path):
    cases = [
        (dict(components=0), supple.InputError, "--components 0: expected a number K or a range A..B"),
        (dict(components=3, select="aic"), supple.InputError, "select: `aic`: expected bic or cv"),
        (dict(components=3, init="random"), supple.InputError, "expected kmeans or time"),
        (dict(components=3, frames=3), supple.InputError, "frames=3, but the demonstrations' frames give P = 2"),
        (dict(components=3, estimator="nope"), supple.InputError, "--estimator nope: no estimator `nope`; the estimators are"),
        (dict(components=3, max_stiffness=-1.0), supple.InputError, "--max-stiffness -1: expected a positive number"),
        (dict(components=900), supple.FitError, "800 data points for 900 components"),
        (dict(components=3, reg=-1.0), supple.FitError, "reg -1 and tol 0.000001 must be ≥ 0"),
    ]
    for kwargs, kind, message in cases:
        with pytest.raises(kind) as e:
            supple.fit(pbdlib, **kwargs)
        assert message in str(e.value), (kwargs, str(e.value))
    with pytest.raises(supple.DataError, match="no such file or folder"):
        supple.fit([tmp_path / "missing.mcap"], 3, frames=2)
    with pytest.raises(supple.InputError, match="the model has no variable `time`"):
        supple.fit(pbdlib, 3, init="time", reg=1e-4).gmr(pbdlib[0]["A"], pbdlib[0]["b"], inputs=["time"])
    with pytest.raises(supple.InputError, match=r"x: expected shape \(1,\) or \(M, 1\)"):
        supple.fit(pbdlib, 3, init="time", reg=1e-4).gmr(pbdlib[0]["A"], pbdlib[0]["b"]).predict(np.zeros((4, 2)))
    with pytest.raises(supple.InputError, match="not a model file|cannot read"):
        supple.load_model(tmp_path / "none.ron")


def test_a_python_estimator_is_the_built_in_one_when_it_computes_the_same(assembly_demos):
    import lab_estimators

    builtin = supple.fit(assembly_demos, 5, estimator="wls-higham", **ASSEMBLY)
    in_python = supple.fit(assembly_demos, 5, estimator=lab_estimators.wls, **ASSEMBLY)
    by_name = supple.fit(assembly_demos, 5, estimator="py:lab_estimators:wls", estimator_params="(ridge: 0.0)", **ASSEMBLY)
    np.testing.assert_allclose(in_python.stiffness, builtin.stiffness, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(by_name.stiffness, builtin.stiffness, rtol=1e-9, atol=1e-9)
    made_by = in_python.summary["made_by"]
    assert made_by["estimator"] == "py:lab_estimators:wls"
    source = made_by["source"]["Python"]
    assert source["callable"] == "lab_estimators:wls" and source["file"].endswith("lab_estimators.py") and len(source["sha256"]) == 64
    assert by_name.summary["made_by"]["params"] == "(ridge: 0.0)"


@pytest.mark.parametrize(
    "name, message",
    [
        ("negative", "estimator `py:lab_estimators:negative` (Python lab_estimators:negative), component 0: the stiffness"),
        ("asymmetric", "is not symmetric"),
        ("not_a_number", "K[1][1] is NaN; expected a finite stiffness, N/m"),
        ("wrong_shape", "returned an array of shape [2, 2]; expected a 3×3 stiffness"),
        ("raises", "raised ValueError('no stiffness for component 0')"),
        ("returns_none", "returned None; expected a 3×3 stiffness"),
    ],
)
def test_a_python_estimators_result_is_held_to_the_contract(assembly_demos, name, message):
    import lab_estimators

    for estimator in [getattr(lab_estimators, name), f"py:lab_estimators:{name}"]:
        with pytest.raises(supple.EstimatorError) as e:
            supple.fit(assembly_demos[:2], 5, estimator=estimator, **ASSEMBLY)
        assert message in str(e.value), str(e.value)


def test_the_arms_limit_and_unknown_python_names_are_refused(assembly_demos):
    import lab_estimators

    with pytest.raises(supple.EstimatorError, match="above the limit|exceeds|largest eigenvalue"):
        supple.fit(assembly_demos[:2], 5, estimator=lab_estimators.stiff, max_stiffness=5000.0, **ASSEMBLY)
    with pytest.raises(supple.InputError, match="cannot import module `no_such_module`"):
        supple.fit(assembly_demos[:2], 5, estimator="py:no_such_module:f", **ASSEMBLY)
    with pytest.raises(supple.InputError, match="module `lab_estimators` has no `nope`"):
        supple.fit(assembly_demos[:2], 5, estimator="py:lab_estimators:nope", **ASSEMBLY)
    with pytest.raises(supple.InputError, match="neither a name nor a function"):
        supple.fit(assembly_demos[:2], 5, estimator=42, **ASSEMBLY)


def test_estimate_stiffness_on_arrays():
    rng = np.random.default_rng(1)
    truth = np.diag([800.0, 400.0, 200.0])
    d = rng.normal(size=(500, 3)) * 0.01
    f = d @ truth.T
    k = supple.estimate_stiffness("wls-higham", d, f, np.ones(500), np.tile(np.eye(3) * 1e-4, (500, 1, 1)))
    np.testing.assert_allclose(k, truth, atol=1e-6)
    with pytest.raises(supple.InputError, match=r"forces: expected shape \(N, 3\) = \(500, 3\)"):
        supple.estimate_stiffness("wls-higham", d, f[:10], np.ones(500), np.tile(np.eye(3), (500, 1, 1)))


def test_the_policy_steps_from_arrays(assembly_demos):
    model = supple.fit(assembly_demos, 5, estimator="wls-higham", **ASSEMBLY)
    policy = model.policy(k_max=3000.0)
    leg = supple.read_recording(assembly_demos[0], topics=["/scene/leg", "/lwr/tool"])
    q = leg["/scene/leg"]["orientation"][-1]
    x, y, z, w = q
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    A = np.stack([np.eye(9), np.kron(np.eye(3), rot)])
    b = np.zeros((2, 9))
    b[1, :3] = leg["/scene/leg"]["position"][-1]
    xi = np.concatenate([leg["/lwr/tool"]["position"][-1], np.zeros(6)])
    cmd = policy.step(xi, A, b)
    assert cmd["stiffness"].shape == (3, 3) and cmd["activations"].shape == (5,)
    assert np.all(np.linalg.eigvalsh(cmd["stiffness"]) <= 3000.0 + 1e-9)
    assert abs(cmd["activations"].sum() - 1.0) < 1e-9
    with pytest.raises(supple.InputError, match=r"xi: expected shape \(D,\) = \(9,\)"):
        policy.step(xi[:3], A, b)
    with pytest.raises(supple.InputError, match="model has no stiffness|without stiffness|no stiffness"):
        supple.fit(assembly_demos[:2], 5, **ASSEMBLY).policy()


def test_ctrl_c_stops_a_long_fit_with_keyboard_interrupt_and_nothing_written(tmp_path):
    script = textwrap.dedent(f"""
        import numpy as np, supple, sys, time
        rng = np.random.default_rng(0)
        xi = rng.normal(size=(400000, 9))
        demo = dict(t=np.arange(400000.0), xi=xi, A=np.stack([np.eye(9)] * 2), b=np.zeros((2, 9)))
        print("fitting", flush=True)
        t0 = time.monotonic()
        try:
            model = supple.fit([demo], 8, max_iter=100000, min_iter=100000, tol=0.0)
            model.save({str(tmp_path / 'model.ron')!r})
        except KeyboardInterrupt:
            print(f"interrupted after {{time.monotonic() - t0:.2f}} s", flush=True)
            sys.exit(7)
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    try:
        assert p.stdout.readline().strip() == "fitting"
        import time

        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        sent = time.monotonic()
        out, err = p.communicate(timeout=30)
        stopped_in = time.monotonic() - sent
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 7, (out, err)
    assert "interrupted after" in out
    # EM and k-means look at the signal every iteration (tens of ms at 400,000 points)
    assert stopped_in < 2.0, f"stopped {stopped_in:.2f} s after SIGINT"
    assert not (tmp_path / "model.ron").exists()
    assert not list(tmp_path.iterdir())


def test_no_leak_over_a_thousand_fits(pbdlib):
    def rss():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

    small = [dict(d, t=d["t"][::10], xi=d["xi"][::10]) for d in pbdlib]
    for _ in range(100):
        supple.fit(small, 2, init="time", reg=1e-4)
    before = rss()
    for _ in range(1000):
        m = supple.fit(small, 2, init="time", reg=1e-4)
        m.centers, m.summary
    grown = rss() - before
    assert grown < 8 << 20, f"RSS grew by {grown / 2**20:.1f} MiB over 1,000 fits"
