"""supple.read_recording: a recording's topics as arrays, against Python's own MCAP
readers (mcap + mcap-ros2-support, skipped where absent); unfinished files; refusals."""

import shutil

import numpy as np
import pytest

import supple


def test_columns_and_shapes_of_a_demonstration(assembly_demos):
    rec = supple.read_recording(assembly_demos[0])
    assert rec.unfinished is None
    assert {"/lwr/tool", "/load/spring", "/scene/leg", "/scene/truth"} <= set(rec)
    tool = rec["/lwr/tool"]
    n = len(tool["stamp"])
    assert n > 1000 and tool["type"] == "PoseStamped"
    assert tool["position"].shape == (n, 3) and tool["orientation"].shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(tool["orientation"], axis=1), 1.0, atol=1e-9)
    assert rec["/load/spring"]["force"].shape[1] == 3 and rec["/load/spring"]["torque"].shape[1] == 3
    truth = rec["/scene/truth"]
    assert truth["stiffness"].shape == (len(truth["stamp"]), 3, 3)
    assert np.all(np.diff(tool["log_time"]) >= 0)
    only = supple.read_recording(assembly_demos[0], topics=["/scene/leg"])
    assert list(only) == ["/scene/leg"]


def test_the_same_values_as_pythons_mcap_readers(assembly_demos):
    reader = pytest.importorskip("mcap.reader")
    decoder = pytest.importorskip("mcap_ros2.decoder")
    rec = supple.read_recording(assembly_demos[1])
    with open(assembly_demos[1], "rb") as f:
        messages = list(reader.make_reader(f, decoder_factories=[decoder.DecoderFactory()]).iter_decoded_messages(topics=["/load/spring", "/scene/truth"]))
    force = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for _, c, _, m in messages if c.topic == "/load/spring"])
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, c, _, m in messages if c.topic == "/load/spring"])
    stiffness = np.array([list(m.stiffness) for _, c, _, m in messages if c.topic == "/scene/truth"]).reshape(-1, 3, 3)
    np.testing.assert_array_equal(rec["/load/spring"]["force"], force)
    np.testing.assert_allclose(rec["/load/spring"]["stamp"], stamps, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rec["/scene/truth"]["stiffness"], stiffness)


def test_an_unfinished_recording_is_read_up_to_its_last_whole_chunk(assembly_demos, tmp_path):
    whole = supple.read_recording(assembly_demos[2])
    data = open(assembly_demos[2], "rb").read()
    cut = tmp_path / "demo.mcap.tmp"
    cut.write_bytes(data[: len(data) // 2])
    part = supple.read_recording(cut)
    assert part.unfinished and "unfinished" in part.unfinished
    n = len(part["/lwr/tool"]["stamp"])
    assert 0 < n < len(whole["/lwr/tool"]["stamp"])
    np.testing.assert_array_equal(part["/lwr/tool"]["position"], whole["/lwr/tool"]["position"][:n])


def test_refusals_name_the_file_and_what_is_wrong(assembly_demos, tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(supple.RecordingError, match="bad.mcap: not an MCAP file"):
        supple.read_recording(bad)
    with pytest.raises(supple.RecordingError, match="cannot read"):
        supple.read_recording(tmp_path / "missing.mcap")
    with pytest.raises(supple.RecordingError, match=r"no topic `/nope`; the recording has .*/lwr/tool"):
        supple.read_recording(assembly_demos[0], topics=["/nope"])
    # bytes overwritten inside the first chunk (its compressed records)
    shutil.copy(assembly_demos[0], tmp_path / "x.mcap")
    with open(tmp_path / "x.mcap", "r+b") as f:
        f.seek(100)
        f.write(b"\xff" * 64)
    with pytest.raises(supple.RecordingError, match="x.mcap: corrupt MCAP data"):
        supple.read_recording(tmp_path / "x.mcap")


def test_to_pandas(assembly_demos):
    pd = pytest.importorskip("pandas")
    table = supple.read_recording(assembly_demos[0])["/scene/truth"].to_pandas()
    assert isinstance(table, pd.DataFrame)
    assert {"stamp", "stiffness.0", "stiffness.8", "force.x", "safe_mode"} <= set(table.columns)
    assert table.index.name == "log_time"


def test_a_fit_refuses_an_unfinished_demonstration_as_the_command_does(assembly_demos, tmp_path):
    from conftest import ASSEMBLY

    data = open(assembly_demos[3], "rb").read()
    cut = tmp_path / "demo.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(supple.DataError, match=r"demo.mcap: .*unfinished.*`supple recover` saves what it holds"):
        supple.fit([assembly_demos[0], cut], 5, **ASSEMBLY)
