"""Readers on the layouts other Myo tools and public data sets write (generated fixtures).

Each layout is written here the way its tool writes it (see docs/myo.md, "Other tools' files"),
then read back and compared with the values written; each refusal checks the line and the reason.
"""

from __future__ import annotations

import numpy as np
import pytest

from hsiopt.errors import FileFormatError
from hsiopt.myo.recording import read_emg_csv, read_imu_csv, read_recording

N = 120
RNG = np.random.default_rng(42)
EMG = RNG.integers(-128, 128, size=(N, 8))
LABELS = np.repeat([0, 3, 0, 5], N // 4)
EMG_NAMES = ",".join(f"emg{k}" for k in range(1, 9))


def rows(values, sep=","):
    return [sep.join(str(int(v)) for v in r) for r in values]


def write(path, lines, newline="\n", bom=False):
    text = newline.join(lines) + newline
    path.write_bytes(("\ufeff" if bom else "").encode() + text.encode())
    return path


def unit_quaternions(n):
    angle = np.linspace(0.0, 1.0, n)
    axis = np.array([0.3, -0.5, 0.81])
    axis /= np.linalg.norm(axis)
    return np.column_stack([np.cos(angle / 2), np.outer(np.sin(angle / 2), axis)])


# ------------------------------------------------------------------------------------------
# EMG layouts


def test_myo_readings_dataset_eight_channels_and_a_label(tmp_path):
    # aljazfrancic/myo-readings-dataset: no header, 8 channels then the class, 200 Hz
    path = write(tmp_path / "2.txt", [f"{r},{k}" for r, k in zip(rows(EMG), LABELS)])
    rec = read_recording(path)
    np.testing.assert_array_equal(rec.emg.emg, EMG)
    np.testing.assert_allclose(rec.emg.t, np.arange(N) / 200.0)
    assert "label" in rec.layout
    # a constant label (a "hibernation" file) too
    path = write(tmp_path / "0.txt", [f"{r},0" for r in rows(EMG)])
    np.testing.assert_array_equal(read_emg_csv(path)[0].emg, EMG)


def test_headerless_time_channels_label(tmp_path):
    t_ms = 1_700_000_000_000 + 5 * np.arange(N)
    path = write(tmp_path / "tl.csv", [f"{t},{r},{k}" for t, r, k in zip(t_ms, rows(EMG), LABELS)])
    emg, _ = read_emg_csv(path)
    np.testing.assert_array_equal(emg.emg, EMG)
    np.testing.assert_allclose(emg.t, np.arange(N) / 200.0, atol=1e-9)


def test_uci_style_tab_separated_time_channels_class(tmp_path):
    # UCI "EMG data for gestures": header time, channel1..channel8, class; tab separated, ms
    header = "\t".join(["time"] + [f"channel{k}" for k in range(1, 9)] + ["class"])
    body = [f"{5 * i}\t{r}\t{k}" for i, (r, k) in enumerate(zip(rows(EMG, "\t"), LABELS))]
    rec = read_recording(write(tmp_path / "1_raw_data.txt", [header] + body))
    np.testing.assert_array_equal(rec.emg.emg, EMG)
    np.testing.assert_allclose(rec.emg.t, np.arange(N) / 200.0)
    assert rec.layout.startswith("time in ms") and "ignored: class" in rec.layout


def test_uci_scaled_values_are_refused_as_not_raw(tmp_path):
    header = "\t".join(["time"] + [f"channel{k}" for k in range(1, 9)] + ["class"])
    body = [f"{5 * i}\t" + "\t".join(f"{v * 1e-5:.5f}" for v in r) + "\t0"
            for i, r in enumerate(EMG)]
    body[0] = "0\t" + "\t".join(["0.00000"] * 8) + "\t0"
    with pytest.raises(FileFormatError, match=r"line 3: column 2: .*not an integer.*scaled"):
        read_emg_csv(write(tmp_path / "uci.txt", [header] + body))


def test_myo_connect_data_capture_files(tmp_path):
    # MyoDataCapture / Myo SDK: emg-<stamp>.csv (timestamp in us, two samples per time stamp),
    # orientation-<stamp>.csv (timestamp,x,y,z,w), accelerometer- and gyro-<stamp>.csv
    t0 = 1_462_391_932_000_000
    t_emg = t0 + 10_000 * (np.arange(N) // 2)
    write(tmp_path / "emg-1462391932.csv",
          ["timestamp," + EMG_NAMES] + [f"{t},{r}" for t, r in zip(t_emg, rows(EMG))])
    m = N // 4
    t_imu = t0 + 2_000 + 20_000 * np.arange(m)
    q = unit_quaternions(m)
    accel = np.column_stack([np.full(m, 0.02), np.full(m, -0.1), np.full(m, -0.99)])
    gyro = np.column_stack([np.linspace(-20, 20, m), np.zeros(m), np.full(m, 3.5)])
    write(tmp_path / "orientation-1462391932.csv",
          ["timestamp,x,y,z,w"] + [f"{t},{x!r},{y!r},{z!r},{w!r}"
                                   for t, (w, x, y, z) in zip(t_imu, q.tolist())])
    write(tmp_path / "orientationEuler-1462391932.csv", ["timestamp,roll,pitch,yaw"])
    for name, values in (("accelerometer", accel), ("gyro", gyro)):
        write(tmp_path / f"{name}-1462391932.csv",
              ["timestamp,x,y,z"] + [f"{t},{a!r},{b!r},{c!r}"
                                     for t, (a, b, c) in zip(t_imu, values.tolist())])
    rec = read_recording(tmp_path / "emg-1462391932.csv")
    np.testing.assert_array_equal(rec.emg.emg, EMG)
    np.testing.assert_allclose(rec.emg.t, 0.01 * (np.arange(N) // 2), atol=1e-9)
    np.testing.assert_allclose(rec.imu.t, 0.002 + 0.02 * np.arange(m), atol=1e-9)  # one clock
    np.testing.assert_allclose(rec.imu.quaternion, q)
    np.testing.assert_allclose(rec.imu.accel, accel)
    np.testing.assert_allclose(rec.imu.gyro, gyro)
    assert "us" in rec.layout and "Myo Connect" in rec.layout
    # one of the three IMU files missing: refused, naming it
    (tmp_path / "gyro-1462391932.csv").unlink()
    with pytest.raises(FileFormatError, match="gyro-1462391932.csv not found"):
        read_recording(tmp_path / "emg-1462391932.csv")


def test_myo_raw_pair_quoted_host_times_moving_flag_raw_imu(tmp_path):
    # myo-raw's record script: <iso>_emg.csv "timestamp","emg1".."emg8","moving" (host
    # time.time() stamps in bursts, every field quoted) and <iso>_imu.csv with raw int16 values
    stamp = "2018-05-01T10:00:00"
    t_emg = 1.525e9 + 0.04 * (np.arange(N) // 8) + 1e-5 * (np.arange(N) % 8)
    lines = [",".join(f'"{x}"' for x in ["timestamp", *EMG_NAMES.split(","), "moving"])]
    lines += [",".join(f'"{x}"' for x in [repr(float(t)), *map(int, r), 0])
              for t, r in zip(t_emg, EMG)]
    write(tmp_path / f"{stamp}_emg.csv", lines, newline="\r\n")
    m = N // 4
    t_imu = 1.525e9 - 0.01 + 0.02 * np.arange(m)
    q = unit_quaternions(m)
    raw_q = np.round(q * 16384).astype(int)
    header = "timestamp,ori_w,ori_x,ori_y,ori_z,accel_1,accel_2,accel_3,gyro_1,gyro_2,gyro_3"
    write(tmp_path / f"{stamp}_imu.csv", [header] + [
        f"{float(t)!r}," + ",".join(map(str, [*qq, 41, -205, -2030, 160, -32, 0]))
        for t, qq in zip(t_imu, raw_q.tolist())])
    rec = read_recording(tmp_path / f"{stamp}_emg.csv")
    np.testing.assert_array_equal(rec.emg.emg, EMG)
    np.testing.assert_allclose(rec.emg.t, t_emg - t_imu[0], atol=1e-6)  # IMU starts first
    np.testing.assert_allclose(rec.imu.t, t_imu - t_imu[0], atol=1e-6)
    np.testing.assert_allclose(rec.imu.quaternion, raw_q / 16384.0)
    np.testing.assert_allclose(rec.imu.accel[0], [41 / 2048, -205 / 2048, -2030 / 2048])
    np.testing.assert_allclose(rec.imu.gyro[0], [10.0, -2.0, 0.0])
    assert "ignored: moving" in rec.layout and "raw int16" in rec.layout


@pytest.mark.parametrize("header,scale", [
    ("Timestamp,EMG1,EMG2,EMG3,EMG4,EMG5,EMG6,EMG7,EMG8,OrientationW,OrientationX,"
     "OrientationY,OrientationZ,AccX,AccY,AccZ,GyroX,GyroY,GyroZ", 1e-6),   # combined export
    ("emg1,emg2,emg3,emg4,emg5,emg6,emg7,emg8,time_ms,", 1e-3),  # time last, trailing comma
    (",Channel_1,Channel_2,Channel_3,Channel_4,Channel_5,Channel_6,Channel_7,Channel_8,"
     "Thumb,Index", None),                                        # pandas index + other columns
    ("Time (s);ch1;ch2;ch3;ch4;ch5;ch6;ch7;ch8;gesture", 1.0),    # ";" with decimal commas
])
def test_channels_found_by_name_among_other_columns(tmp_path, header, scale):
    t = np.arange(N) / 200.0
    names = [h for h in header.replace(";", ",").split(",")]
    lines = [header]
    for i, r in enumerate(EMG):
        if names[0] == "Timestamp":
            fields = [str(1_600_000_000_000_000 + 5000 * i), *map(str, r)] + ["0.5"] * 10
        elif names[0] == "emg1":
            fields = [*map(str, r), repr(1.7e12 + 1000 * float(t[i])), ""]
        elif names[0] == "":
            fields = [str(i), *map(str, r), "0.25", "0.5"]
        else:
            fields = [f"{t[i]:.3f}".replace(".", ","), *map(str, r), "fist"]
        lines.append((";" if ";" in header else ",").join(fields))
    rec = read_recording(write(tmp_path / "x.csv", lines, bom=True))
    np.testing.assert_array_equal(rec.emg.emg, EMG)
    np.testing.assert_allclose(rec.emg.t, t, atol=1e-9)
    if scale is not None:
        assert rec.layout.startswith(f"time in {dict([(1.0, 's'), (1e-3, 'ms'), (1e-6, 'us')])[scale]}")


def test_imu_csv_with_named_columns_in_si_units(tmp_path):
    m = 30
    q = unit_quaternions(m)
    header = "Timestamp,Quat_w,Quat_x,Quat_y,Quat_z,Acc_x,Acc_y,Acc_z,Gyro_x,Gyro_y,Gyro_z,Mag_x"
    body = [f"{1000 + 20 * i}," + ",".join(repr(float(v)) for v in q[i]) + ",0.0,0.5,-9.7,1,2,3,7"
            for i in range(m)]
    imu, gaps = read_imu_csv(write(tmp_path / "imu.csv", [header] + body))
    np.testing.assert_allclose(imu.t, 0.02 * np.arange(m))
    np.testing.assert_allclose(imu.quaternion, q)
    np.testing.assert_allclose(imu.accel[0], np.array([0.0, 0.5, -9.7]) / 9.80665)
    np.testing.assert_allclose(imu.gyro[0], [1, 2, 3])
    assert gaps == []


# ------------------------------------------------------------------------------------------
# refusals


@pytest.mark.parametrize("lines,message", [
    (["time,ch1,ch2,ch3,ch4,ch5,ch6,ch7,label"] + [f"{5 * i},{r}" for i, r in
                                                   enumerate(rows(EMG[:, :8]))],
     r"line 1: cannot find 8 EMG channel columns.*found ch1\.\.ch7"),
    (["a,b,c,d,e,f,g,h,i,j"] + rows(RNG.integers(0, 9, (N, 10))),
     "line 1: cannot find 8 EMG channel columns"),
    (["timestamp,time_ms," + EMG_NAMES] + [f"{i},{i},{r}" for i, r in enumerate(rows(EMG))],
     "several time columns"),
    (["ch1,ch2,ch3,ch4,ch5,ch6,ch7,ch8," + EMG_NAMES] + [f"{r},{r}" for r in rows(EMG)],
     "two sets of 8 EMG channel columns"),
    ([EMG_NAMES + "," + EMG_NAMES] + [f"{r},{r}" for r in rows(EMG)], "'emg1' appears twice"),
    (["time_ms," + EMG_NAMES] + [f"{i * 0.005:.3f},{r}" for i, r in enumerate(rows(EMG))],
     "'time_ms' says ms, but its spacing fits s"),
    ([f"{r},{v}" for r, v in zip(rows(EMG), RNG.integers(-128, 128, N))],
     "line 1: 9 columns: expected time \\+ 8 EMG channels.*not a label"),
    ([f"{r},{v},{w}" for r, v, w in zip(rows(EMG), RNG.integers(-128, 128, N), LABELS)],
     "line 1: 10 columns without a header"),
    (["e1,e2,e3,e4,e5,e6,e7,class"] + rows(EMG), "cannot find 8 EMG channel columns"),
])
def test_ambiguous_or_foreign_emg_files_are_refused(tmp_path, lines, message):
    path = write(tmp_path / "bad.csv", lines)
    with pytest.raises(FileFormatError, match=message) as info:
        read_emg_csv(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("lines,message", [
    (["timestamp,x,y,z"] + ["1,0,0,1"] * 5, r"line 1: unrecognised IMU header \(no column for "
                                               "quaternion w"),
    (["qw,qx,qy,qz,ax,ay,az,gx,gy,gz"] + ["1,0,0,0,0,0,1,0,0,0"] * 5, "no time column"),
    (["1,1,0,0,0,0,0,1,0,0,0"] * 5, "needs a header"),
    (["time,qw,qx,qy,qz,ax,ay,az,gx,gy,gz"] + [f"{i * 0.02},2,0,0,0,0,0,1,0,0,0"
                                               for i in range(5)], "median norm 2"),
    (["time,qw,qx,qy,qz,ax,ay,az,gx,gy,gz"] + [f"{i * 0.02},1,0,0,0,0,0,100,0,0,0"
                                               for i in range(5)], "about 1 g"),
])
def test_unrecognised_imu_files_are_refused(tmp_path, lines, message):
    with pytest.raises(FileFormatError, match=message):
        read_imu_csv(write(tmp_path / "imu.csv", lines))


def test_gestures_cli_warns_when_time_stamps_disagree_with_the_rate(tmp_path, capsys):
    from hsiopt.cli.gestures import _timing_warnings
    from hsiopt.myo.recording import Recording
    from hsiopt.myo.samples import EmgBlock, ImuBlock

    empty = ImuBlock(t=np.zeros(0), quaternion=np.zeros((0, 4)), accel=np.zeros((0, 3)),
                     gyro=np.zeros((0, 3)))
    t = np.arange(2000) / 200.0
    t[1000:] += 1.0  # 1 s of packets lost
    rec = Recording(emg=EmgBlock(t=t, emg=np.zeros((2000, 8), np.int8)), imu=empty)
    (message,) = _timing_warnings(rec, 200.0, "x.csv")
    assert "~200 samples are missing" in message
    assert _timing_warnings(rec, 200.0 * 2000 / 2200, "x.csv") == []  # or it is that rate
    steady = Recording(emg=EmgBlock(t=np.arange(2000) / 200.0, emg=np.zeros((2000, 8), np.int8)),
                       imu=empty)
    assert _timing_warnings(steady, 200.0, "x.csv") == []
    assert "too many" in _timing_warnings(steady, 100.0, "x.csv")[0]


def test_gestures_train_on_a_short_recording_is_one_clear_line(tmp_path, capsys):
    from hsiopt.cli import main

    path = write(tmp_path / "short.csv", rows(RNG.integers(-128, 128, (2000, 8))))
    status = main(["gestures", "train", str(path), "-o", str(tmp_path / "m.json")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert "calibration too short: 2000 samples = 10.0 s at 200 Hz" in err[0]
    assert "needs 15 s" in err[0]


def test_myo_connect_sensor_files_without_common_stamps(tmp_path):
    # equally long files are joined row by row; otherwise refused
    m = 20
    q = unit_quaternions(m)
    write(tmp_path / "emg-5.csv", ["timestamp," + EMG_NAMES] +
          [f"{5000 * i},{r}" for i, r in enumerate(rows(EMG))])
    write(tmp_path / "orientation-5.csv", ["timestamp,x,y,z,w"] + [
        f"{20000 * i},{x!r},{y!r},{z!r},{w!r}" for i, (w, x, y, z) in enumerate(q.tolist())])
    write(tmp_path / "accelerometer-5.csv",
          ["timestamp,x,y,z"] + [f"{20000 * i + 7},0,0,-1" for i in range(m)])
    write(tmp_path / "gyro-5.csv", ["timestamp,x,y,z"] + [f"{20000 * i + 9},{i},0,0" for i in range(m)])
    rec = read_recording(tmp_path / "emg-5.csv")
    np.testing.assert_allclose(rec.imu.quaternion, q)
    np.testing.assert_allclose(rec.imu.gyro[:, 0], np.arange(m))
    assert "row by row" in rec.layout
    write(tmp_path / "gyro-5.csv", ["timestamp,x,y,z"] + [f"{20000 * i + 9},{i},0,0" for i in range(m - 3)])
    with pytest.raises(FileFormatError, match="gyro-5.csv: its time stamps do not match"):
        read_recording(tmp_path / "emg-5.csv")


def test_pointer_decode_reads_myo_connect_files_like_the_hsiopt_recording(tmp_path, capsys):
    import json

    from hsiopt.cli import main

    calib, model = tmp_path / "calib.csv", tmp_path / "model.json"
    assert main(["gestures", "synth", str(calib), "--calibration", "--seed", "1"]) == 0
    assert main(["gestures", "train", str(calib), "-o", str(model), "--iterations", "0"]) == 0
    assert main(["myo", "record", str(tmp_path / "s"), "--synthetic", "--seconds", "6",
                 "--seed", "3"]) == 0
    capsys.readouterr()
    own = read_recording(tmp_path / "s")
    t0 = 1_462_391_932_000_000
    te = t0 + np.round(own.emg.t * 1e6).astype(np.int64)
    ti = t0 + np.round(own.imu.t * 1e6).astype(np.int64)
    write(tmp_path / "emg-9.csv", ["timestamp," + EMG_NAMES] +
          [f"{t},{r}" for t, r in zip(te, rows(own.emg.emg))])
    write(tmp_path / "orientation-9.csv", ["timestamp,x,y,z,w"] + [
        f"{t},{x!r},{y!r},{z!r},{w!r}" for t, (w, x, y, z) in zip(ti, own.imu.quaternion.tolist())])
    for name, values in (("accelerometer", own.imu.accel), ("gyro", own.imu.gyro)):
        write(tmp_path / f"{name}-9.csv", ["timestamp,x,y,z"] + [
            f"{t},{a!r},{b!r},{c!r}" for t, (a, b, c) in zip(ti, values.tolist())])
    outputs = []
    for recording in (tmp_path / "s", tmp_path / "emg-9.csv"):
        assert main(["pointer", "decode", str(model), str(recording), "--json"]) == 0
        payload = json.loads(capsys.readouterr().out)
        payload.pop("recording")
        outputs.append(payload)
    assert outputs[0]["imu_samples"] == len(own.imu) > 0
    events = [payload.pop("events") for payload in outputs]
    assert outputs[0] == outputs[1]
    assert len(events[0]) == len(events[1]) > 0
    for a, b in zip(*events):  # times differ by float rounding (1e-16 s) only
        assert {k: v for k, v in a.items() if k != "t"} == {k: v for k, v in b.items() if k != "t"}
        assert a["t"] == pytest.approx(b["t"], abs=1e-9)
