"""The Python package against the Python stack, side by side in one run (BENCHMARKS.md,
"Python"): one EM iteration from Python against scikit-learn's GaussianMixture and the
NumPy TP-GMM of ../shared/tools, the overhead of a one-point GMR predict, and
read_recording against Python's mcap + mcap-ros2-support.

    python3 scripts/bench_python.py --demos DIR [--repeats 7] [--only em,predict,recordings]

DIR holds MCAP demonstrations (*.mcap, searched recursively: the main job's `demos/`
folder). Needs the package (pip install ./python), numpy, scipy, scikit-learn, mcap and
mcap-ros2-support. Prints one JSON object of medians (seconds); every figure is the median
of `--repeats` timings.
"""

import argparse
import glob
import json
import os
import statistics
import sys
import time
import timeit
import warnings

import numpy as np

import supple


def median_of(f, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def benchmark_case(frames):
    """numpy_em_bench.py's case: N = 27,000, D = 9, K = 5; ξ ~ N(0, I); frame 0 the
    identity, frame 1 (with frames=2) a random rotation with a random offset per point."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    n, d = 27000, 9
    xi = rng.normal(size=(n, d))
    A = np.zeros((n, frames, d, d))
    b = np.zeros((n, frames, d))
    A[:, 0] = np.eye(d)
    if frames == 2:
        r = Rotation.random(n, random_state=3).as_matrix()
        for k in range(3):
            A[:, 1, 3 * k:3 * k + 3, 3 * k:3 * k + 3] = r
        b[:, 1, :3] = rng.normal(size=(n, 3))
    return dict(t=np.arange(n) * 0.01, xi=xi, A=A, b=b)


def per_iteration(fit_with, repeats, few=1, many=21):
    """(time of `many` iterations − time of `few`) / (many − few): the iteration alone,
    without the initialisation and the call."""
    t_few = median_of(lambda: fit_with(few), repeats)
    t_many = median_of(lambda: fit_with(many), repeats)
    return (t_many - t_few) / (many - few)


def em(repeats):
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../shared/tools"))
    out = {}
    for frames in (1, 2):
        demo = benchmark_case(frames)
        for threads in (0, 1):
            fit = lambda it: supple.fit([demo], 5, init="time", min_iter=it, max_iter=it, tol=0.0, threads=threads)
            out[f"supple_P{frames}_threads{threads or 'all'}"] = per_iteration(fit, repeats)
        # the same frame-local data scikit-learn fits: P = 1 is a GMM on ξ; P = 2 a GMM on
        # the two frames' views stacked (18 dimensions, full covariances: more work than the
        # TP-GMM's two 9×9 blocks)
        local = np.concatenate([np.linalg.solve(demo["A"][:, j], (demo["xi"] - demo["b"][:, j])[..., None])[..., 0] for j in range(frames)], axis=1)
        def sk(it):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ConvergenceWarning)
                GaussianMixture(5, covariance_type="full", max_iter=it, tol=0.0, init_params="random_from_data", random_state=0, reg_covar=1e-6).fit(local)
        out[f"sklearn_P{frames}"] = per_iteration(sk, repeats)
        try:
            import tpgmm_numpy as T

            xf = T.frame_data(demo["xi"], demo["A"], demo["b"])
            rng = np.random.default_rng(7)
            k, p, d = 5, frames, 9
            state = [np.ones(k) / k, xf[:, rng.choice(len(demo["xi"]), k)].copy(), np.broadcast_to(np.eye(d), (p, k, d, d)).copy()]

            def numpy_iteration():
                h, _ = T.e_step(xf, *state)
                state[:] = T.m_step(xf, h, 1e-8)

            out[f"numpy_P{frames}"] = median_of(numpy_iteration, repeats)
        except ImportError:
            pass
    return out


def predict(repeats):
    rng = np.random.default_rng(1)
    demos = []
    for m in range(4):
        t = np.linspace(0, 1, 200)
        xi = np.column_stack([t, np.sin(3 * t + m), np.cos(2 * t) + 0.01 * rng.normal(size=200)])
        demos.append(dict(t=t, xi=xi, A=np.stack([np.eye(3)] * 2), b=np.zeros((2, 3))))
    model = supple.fit(demos, 5, init="time", reg=1e-4)
    g = model.gmr(demos[0]["A"], demos[0]["b"])
    x = np.array([0.5])
    calls = 20000
    per_call = statistics.median(timeit.repeat(lambda: g.predict(x), number=calls, repeat=repeats)) / calls
    batch = np.linspace(0, 1, calls)[:, None]
    per_point_batched = median_of(lambda: g.predict(batch), repeats) / calls
    return {"predict_one_point": per_call, "predict_per_point_in_a_batch_of_20000": per_point_batched}


def recordings(files, repeats):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    total = sum(os.path.getsize(f) for f in files)

    def ours():
        for f in files:
            supple.read_recording(f)

    def theirs():
        for f in files:
            with open(f, "rb") as fh:
                for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                    pass

    def two_threads(topics=None):
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(2) as pool:
            list(pool.map(lambda f: supple.read_recording(f, topics), files))

    # the command's own reader, as `supple fit` loads (one thread per core, its three topics):
    # the load_seconds of a fit of one iteration
    def command_loader():
        m = supple.fit(files, 5, frame_topics=["/scene/leg"], wrench_topic="/load/spring", sample_hz=100.0, max_frame_age=0.1,
                       min_iter=1, max_iter=1, init="time")
        return m.summary["load_seconds"]

    t_ours = median_of(ours, repeats)
    t_two = median_of(two_threads, repeats)
    # the loader's three topics only, as it reads them
    t_two_three = median_of(lambda: two_threads(["/lwr/tool", "/load/spring", "/scene/leg"]), repeats)
    t_cmd = statistics.median(command_loader() for _ in range(repeats))
    t_theirs = median_of(theirs, max(1, repeats // 3))
    mb = lambda t: total / t / 1e6
    return {"files": len(files), "bytes": total, "read_recording": t_ours, "read_recording_two_threads": t_two, "read_recording_two_threads_three_topics": t_two_three,
            "command_loader": t_cmd, "mcap_python": t_theirs, "read_recording_MB_per_s": mb(t_ours),
            "read_recording_two_threads_MB_per_s": mb(t_two), "read_recording_two_threads_three_topics_MB_per_s": mb(t_two_three), "command_loader_MB_per_s": mb(t_cmd), "mcap_python_MB_per_s": mb(t_theirs)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--demos", required=True)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--only", help="em, predict, recordings (comma-separated; all by default)")
    a = ap.parse_args()
    files = sorted(glob.glob(os.path.join(a.demos, "**", "*.mcap"), recursive=True))
    if not files:
        sys.exit(f"{a.demos}: no .mcap files")
    out = {"supple": supple.__version__, "numpy": np.__version__}
    import sklearn

    out["sklearn"] = sklearn.__version__
    parts = sys.argv[sys.argv.index("--only") + 1].split(",") if "--only" in sys.argv else ["em", "predict", "recordings"]
    if "em" in parts:
        out.update(em(a.repeats))
    if "predict" in parts:
        out.update(predict(a.repeats))
    if "recordings" in parts:
        out.update(recordings(files, a.repeats))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
