"""`gnc log export`: MCAP, Parquet and CSV read back by their own readers equal the log."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from mcap.reader import make_reader

from gnc.cli import main
from gnc.errors import ArgumentError
from gnc.logexport import default_output, export_log, load_log
from gnc.logexport.columns import column_data, columns
from gnc.rt.runlog import RunLog


@pytest.fixture(scope="module")
def sim_log(voyager_library) -> RunLog:
    """A short 4-corner run (EKF, noisy mocap) of the compiled Voyager bundle, plus hand-made
    extremes: NaN, +-inf, a subnormal, -0.0, large ints and booleans."""
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.scenario import four_corner

    log = run(
        four_corner("voyager", observer="ekf", max_duration_s=3.0), runtime.load(voyager_library)
    ).log
    arrays = {n: np.array(log[n]) for n in log.channels}
    n = len(log)
    arrays["x_hat"][1, 0], arrays["x_hat"][2, 1], arrays["x_hat"][3, 2] = np.inf, -np.inf, 5e-324
    arrays["x_hat"][4, 3], arrays["pose_meas"][5] = -0.0, np.nan
    arrays["armed"] = np.arange(n) % 3 == 0
    arrays["safe_mask"] = (np.arange(n) * 7919 - 2**40).astype(np.int64)
    units = {**dict(log.units), "armed": "1", "safe_mask": "1"}
    return RunLog.from_arrays(arrays, units, meta=dict(log.meta))


def _same(a: RunLog, b: RunLog) -> None:
    assert list(a.channels) == list(b.channels) and a.channels == b.channels
    for n in a.channels:
        assert a[n].dtype == b[n].dtype, n
        np.testing.assert_array_equal(a[n], b[n], err_msg=n)
        # bit-exact, -0.0 and the NaN positions included
        assert a[n].tobytes() == b[n].tobytes() or np.isnan(a[n]).any(), n
    assert json.dumps(dict(a.meta), sort_keys=True) == json.dumps(dict(b.meta), sort_keys=True)


def _not_json(name: str) -> None:
    raise AssertionError(f"{name} is not JSON (JSON.parse in Foxglove refuses it)")


def test_the_sim_log_has_nan_and_every_channel_described(sim_log):
    assert np.isnan(sim_log["pose_meas"]).any()
    assert sim_log.missing_metadata == ()


def test_mcap_round_trip_with_mcap_s_own_reader(sim_log, tmp_path):
    path = export_log(sim_log, "mcap", tmp_path / "run.mcap")
    _same(sim_log, load_log(path))  # gnc.rt.log_mcap.read_mcap
    # independently: mcap's reader, the JSON of every message, the log time in ns
    t = sim_log["t"]
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == {f"/gnc/{n}" for n in sim_log.channels}
        x_hat, stamps = [], []
        for _s, ch, msg in reader.iter_messages(topics=["/gnc/x_hat"]):
            doc = json.loads(msg.data, parse_constant=_not_json)  # strict JSON (browsers)
            x_hat.append([doc[k] for k in ("north", "east", "psi", "u", "v", "r")])
            stamps.append(msg.log_time)
            assert ch.message_encoding == "json"
    np.testing.assert_array_equal(np.array(x_hat, dtype=float), sim_log["x_hat"])
    assert stamps == [round(v * 1e9) for v in t]
    assert summary.statistics.message_count == len(sim_log) * len(sim_log.channels)


def test_mcap_schema_and_channel_metadata_name_units_and_frames(sim_log, tmp_path):
    path = export_log(sim_log, "mcap", tmp_path / "run.mcap")
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic = {c.topic: c for c in summary.channels.values()}
    tau = by_topic["/gnc/tau_cmd"]
    assert tau.metadata["unit"] == "N, N, N m" and tau.metadata["frame"] == "body"
    assert tau.metadata["components"] == "X,Y,N"
    schema = summary.schemas[tau.schema_id]
    assert schema.encoding == "jsonschema"
    props = json.loads(schema.data)["properties"]
    assert props["N"]["unit"] == "N m" and props["X"]["frame"] == "body"
    x = json.loads(summary.schemas[by_topic["/gnc/x"].schema_id].data)["properties"]
    assert (x["north"]["unit"], x["north"]["frame"], x["r"]["unit"]) == ("m", "NED", "rad/s")
    assert by_topic["/gnc/t"].metadata["unit"] == "s"


def test_parquet_round_trip_with_pyarrow_and_pandas(sim_log, tmp_path):
    path = export_log(sim_log, "parquet", tmp_path / "run.parquet")
    _same(sim_log, load_log(path))  # gnc.logexport.parquet.read_parquet
    table = pq.read_table(path)
    df = pd.read_parquet(path)
    cols = columns(sim_log)
    assert table.column_names == [c.name for c in cols] == list(df.columns)
    assert {"x_north", "x_east", "x_psi", "tau_cmd_N", "f_tunnel"} <= set(df.columns)
    for c in cols:
        ref = column_data(sim_log, c)
        got = df[c.name].to_numpy()
        assert got.dtype == ref.dtype, c.name
        np.testing.assert_array_equal(got, ref, err_msg=c.name)
        assert table.schema.field(c.name).metadata[b"unit"].decode() == c.unit
    units = json.loads(table.schema.metadata[b"gnc.units"])
    assert units["x_psi"] == "rad" and units["tau_cmd_N"] == "N m" and units["t"] == "s"


def test_csv_round_trip_with_numpy(sim_log, tmp_path):
    path = export_log(sim_log, "csv", tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    cols = columns(sim_log)
    assert lines[0].split(",") == [c.name for c in cols]
    assert lines[1].split(",") == [c.unit for c in cols]  # no unit holds a comma
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    assert data.shape == (len(sim_log), len(cols))
    for j, c in enumerate(cols):
        np.testing.assert_array_equal(data[:, j], column_data(sim_log, c).astype(float), c.name)
    ints = np.loadtxt(path, delimiter=",", skiprows=2, dtype=np.int64,
                      usecols=[c.name for c in cols].index("safe_mask"))  # fmt: skip
    np.testing.assert_array_equal(ints, sim_log["safe_mask"])


def test_cli_export_of_a_single_file_log(sim_log, tmp_path, capsys):
    src = tmp_path / "run.npz"
    sim_log.save(src)
    for fmt in ("parquet", "mcap", "csv"):
        assert main(["log", "export", str(src), "--to", fmt]) == 0
        assert default_output(src, fmt).is_file()
    out = capsys.readouterr()
    assert f"wrote {tmp_path / 'run.parquet'} ({len(sim_log)} samples" in out.out
    assert "lack unit/frame metadata" not in out.err
    _same(sim_log, load_log(tmp_path / "run.mcap"))
    assert main(["log", "export", str(src), "--to", "mcap", "--out", str(tmp_path / "o.mcap")]) == 0
    assert (tmp_path / "o.mcap").is_file()


def test_cli_notes_channels_without_metadata_and_refuses_non_logs(tmp_path, capsys):
    log = RunLog.from_arrays({"t": np.arange(3.0), "q": np.ones((3, 2))}, {"t": "s", "q": "?"})
    log.save(tmp_path / "d")
    assert main(["log", "export", str(tmp_path / "d"), "--to", "csv"]) == 0
    err = capsys.readouterr().err
    assert "1 of 2 channels lack unit/frame metadata" in err and ": q" in err
    assert (tmp_path / "d.csv").read_text().splitlines()[:2] == ["t,q_0,q_1", "s,?,?"]
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    assert main(["log", "export", str(tmp_path / "nothing"), "--to", "mcap"]) == 2
    assert "is not a run log" in capsys.readouterr().err


def test_mcap_needs_the_time_channel(tmp_path):
    log = RunLog.from_arrays({"x": np.ones((2, 6))}, {"x": "m"})
    with pytest.raises(ArgumentError, match="time channel 't'"):
        export_log(log, "mcap", tmp_path / "a.mcap")


def test_mcap_ros2_topics_decode_with_rosbags(sim_log, tmp_path):
    """``--ros2``: CDR messages with ``ros2msg`` schemas, decoded by rosbags (an independent
    CDR decoder and message store): the estimate's odometry in ENU/FLU (REP-103), the
    commanded wrench in FLU; the JSON channels still read back exactly."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    path = export_log(sim_log, "mcap", tmp_path / "ros.mcap", ros2=True)
    _same(sim_log, load_log(path))
    odom, wrench, stamps, schemas = [], [], [], {}
    with open(path, "rb") as f:
        for schema, ch, msg in make_reader(f).iter_messages(
            topics=["/gnc/ros2/odom", "/gnc/ros2/force_command", "/tf"], log_time_order=False
        ):
            assert ch.message_encoding == "cdr" and schema.encoding == "ros2msg"
            schemas[schema.name] = schema.data.decode()
            m = ts.deserialize_cdr(msg.data, schema.name)
            if ch.topic == "/gnc/ros2/odom":
                odom.append(m)
                stamps.append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, msg.log_time))
            elif ch.topic == "/gnc/ros2/force_command":
                wrench.append(m)
            else:
                assert m.transforms[0].child_frame_id == "base_link"
    for name, text in schemas.items():
        assert text == ts.generate_msgdef(name, ros_version=2)[0], name
    xh, tau = sim_log["x_hat"], sim_log["tau_cmd"]
    assert len(odom) == len(wrench) == len(sim_log)
    finite = np.all(np.isfinite(xh), axis=1)
    pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in odom])
    np.testing.assert_array_equal(pos[finite], xh[finite][:, [1, 0]])  # ENU = (east, north)
    q = np.array([[m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in odom])
    yaw_enu = 2.0 * np.arctan2(q[:, 0], q[:, 1])
    err = np.angle(np.exp(1j * (np.pi / 2 - yaw_enu - xh[:, 2])))
    assert np.max(np.abs(err[finite])) < 1e-12
    assert [m.child_frame_id for m in odom[:1]] == ["base_link"]
    fw = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.torque.z] for m in wrench])
    np.testing.assert_array_equal(fw, tau * [1.0, -1.0, -1.0])  # FRD -> FLU
    assert max(abs(a - b) for a, b in stamps) < 1000  # header stamp = log time (< 1 us)
    with pytest.raises(ArgumentError, match="MCAP"):
        export_log(sim_log, "csv", tmp_path / "x.csv", ros2=True)
