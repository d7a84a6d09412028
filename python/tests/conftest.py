"""Fixtures of the Python package's tests: the repository, the `supple` command built
beside the package (SUPPLE_BIN, which the Rust test that runs these sets), the PbDlib data
of ../shared/data (skipped, with a message, where absent), and demonstrations of the main
job's scene recorded by the command."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
PBDLIB = REPO.parent / "shared" / "data" / "pbdlib-tpgmm"
sys.path.insert(0, str(HERE))


def supple_bin() -> str:
    found = os.environ.get("SUPPLE_BIN") or shutil.which("supple")
    if not found:
        pytest.skip("no `supple` command: set SUPPLE_BIN (tests/python.rs does)")
    return found


@pytest.fixture(scope="session")
def supple_cmd():
    return supple_bin()


@pytest.fixture(scope="session")
def pbdlib():
    """The four PbDlib demonstrations as dicts of arrays (t, xi = [t, x1, x2], A (2, 3, 3), b (2, 3))."""
    if not PBDLIB.exists():
        pytest.skip(f"{PBDLIB} is absent")
    demos = []
    for m in range(1, 5):
        d = np.loadtxt(PBDLIB / f"Data0{m}.txt")
        par = np.loadtxt(PBDLIB / f"Param0{m}.txt").reshape(2, 4, 3)
        demos.append(dict(t=d[:, 0].copy(), xi=d.copy(), A=par[:, 1:, :].copy(), b=par[:, 0, :].copy(), name=f"demo{m}"))
    return demos


def write_csv(demos, folder: Path):
    """The demonstrations as supple's CSV demonstrations (t, xi_C, A{j}_{r}_{c}, b{j}_{r})."""
    folder.mkdir(parents=True, exist_ok=True)
    files = []
    for k, dm in enumerate(demos):
        p = len(dm["A"])
        d = dm["xi"].shape[1]
        head = ["t"] + [f"xi_{c}" for c in range(d)]
        for j in range(p):
            head += [f"A{j}_{r}_{c}" for r in range(d) for c in range(d)]
            head += [f"b{j}_{r}" for r in range(d)]
        frame = []
        for j in range(p):
            frame += list(dm["A"][j].ravel()) + list(dm["b"][j])
        rows = [",".join(repr(float(v)) for v in [dm["t"][n], *dm["xi"][n], *frame]) for n in range(len(dm["t"]))]
        path = folder / f"demo{k + 1}.csv"
        path.write_text(",".join(head) + "\n" + "\n".join(rows) + "\n")
        files.append(str(path))
    return files


@pytest.fixture(scope="session")
def assembly_demos(tmp_path_factory, supple_cmd):
    """Four demonstrations of the main job's scene (one per leg, the table at a corner
    each), recorded by the command's record stage: MCAP files."""
    root = tmp_path_factory.mktemp("assembly")
    files = []
    for leg in range(4):
        out = root / f"leg{leg}"
        r = subprocess.run(
            [supple_cmd, "run", str(REPO / "pipelines/assembly/record.ron"), "--quiet", "--out", str(out),
             "--set", f"scene.situation=Leg({leg})", "--set", f"scene.scene=(place_corner: Some({leg}))"],
            capture_output=True, text=True, timeout=300,
        )
        assert r.returncode == 0, r.stderr
        files.append(str(out / "demo.mcap"))
    return files


# the options that read the main job's demonstrations (pipelines/assembly/ci.ron's fit)
ASSEMBLY = dict(frame_topics=["/scene/leg"], wrench_topic="/load/spring", sample_hz=50.0, max_frame_age=0.1)
ASSEMBLY_FLAGS = ["--frames", "2", "--pose-topic", "/lwr/tool", "--wrench-topic", "/load/spring", "--frame-topic", "/scene/leg",
                  "--sample-hz", "50", "--max-frame-age", "0.1"]
