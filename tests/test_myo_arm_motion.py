"""Planar arm model: quaternion conventions, Euler kinematics, polygon paths, simulated IMU."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from hsiopt.errors import InputError
from hsiopt.myo.arm_motion import (
    euler_from_quaternion,
    euler_rates_from_gyro,
    fingertip_from_orientation,
    gyro_from_euler_rates,
    pentagon,
    point_on_polygon,
    polygon_perimeter,
    quaternion_from_euler,
    regular_polygon,
    simulate_arm_imu,
    trace_polygon_path,
    yaw_pitch_from_quaternion,
)


def _scipy_quaternion(yaw, pitch, roll):
    """Intrinsic Z-Y-X rotation from scipy, reordered to (w, x, y, z)."""
    xyzw = Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll])).as_quat()
    return np.column_stack([xyzw[:, 3], xyzw[:, :3]])


def _qmul(a, b):
    w1, x1, y1, z1 = a.T
    w2, x2, y2, z2 = b.T
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=-1)


def test_quaternion_matches_scipy_intrinsic_zyx():
    rng = np.random.default_rng(0)
    yaw, pitch, roll = rng.uniform(-3, 3, 200), rng.uniform(-1.5, 1.5, 200), rng.uniform(-3, 3, 200)
    ours = quaternion_from_euler(yaw, pitch, roll)
    ref = _scipy_quaternion(yaw, pitch, roll)
    # q and -q are the same rotation
    sign = np.sign(np.sum(ours * ref, axis=1))[:, None]
    np.testing.assert_allclose(ours, sign * ref, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    yaw=st.floats(-3.1, 3.1), pitch=st.floats(-1.5, 1.5), roll=st.floats(-3.1, 3.1),
    scale=st.floats(0.5, 2.0),
)
def test_round_trip_quaternion_to_yaw_pitch(yaw, pitch, roll, scale):
    q = scale * quaternion_from_euler(yaw, pitch, roll)  # non-unit input is normalised
    y, p, r = euler_from_quaternion(q)
    assert y == pytest.approx(yaw, abs=1e-9)
    assert p == pytest.approx(pitch, abs=1e-9)
    assert r == pytest.approx(roll, abs=1e-9)
    np.testing.assert_allclose(yaw_pitch_from_quaternion(q), [yaw, pitch], atol=1e-9)


def test_euler_angles_match_scipy_decomposition():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(100, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    yaw, pitch, roll = euler_from_quaternion(q)
    ref = Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]])).as_euler("ZYX")
    np.testing.assert_allclose(np.column_stack([yaw, pitch, roll]), ref, atol=1e-9)


def test_axis_semantics_yaw_right_pitch_up():
    # world frame x forward, y right, z down: yaw > 0 turns the forearm (sensor x) to the right
    x_axis = Rotation.from_quat(np.roll(quaternion_from_euler(0.3, 0.0, 0.0), -1)).apply([1, 0, 0])
    assert x_axis[1] > 0
    x_axis = Rotation.from_quat(np.roll(quaternion_from_euler(0.0, 0.3, 0.0), -1)).apply([1, 0, 0])
    assert x_axis[2] < 0  # z is down, so the forearm is raised


def test_gyro_equals_body_rate_from_quaternion_derivative():
    t = np.linspace(0.0, 2.0, 4001)
    yaw, pitch, roll = 0.4 * np.sin(2 * t), 0.3 * np.cos(3 * t), 0.2 + 0.1 * t
    q = quaternion_from_euler(yaw, pitch, roll)
    gyro = gyro_from_euler_rates(np.gradient(yaw, t), np.gradient(pitch, t), pitch, roll,
                                 np.gradient(roll, t))
    # independent: omega_body = 2 conj(q) ⊗ dq/dt
    omega = 2 * _qmul(q * np.array([1, -1, -1, -1]), np.gradient(q, t, axis=0))[:, 1:]
    np.testing.assert_allclose(np.rad2deg(omega)[5:-5], gyro[5:-5], atol=1e-3)
    rates = euler_rates_from_gyro(q, gyro)
    np.testing.assert_allclose(rates[:, 0], np.gradient(yaw, t), atol=1e-9)
    np.testing.assert_allclose(rates[:, 1], np.gradient(pitch, t), atol=1e-9)


def test_polygon_helpers():
    v = pentagon(0.15)
    assert v.shape == (5, 2)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 0.15)
    np.testing.assert_allclose(v[0], [0.0, 0.15], atol=1e-15)
    side = 2 * 0.15 * np.sin(np.pi / 5)
    assert polygon_perimeter(v) == pytest.approx(5 * side)
    np.testing.assert_allclose(point_on_polygon(v, [0.0, side, 5 * side, 2.5 * side]),
                               [v[0], v[1], v[0], (v[2] + v[3]) / 2], atol=1e-12)
    with pytest.raises(InputError):
        regular_polygon(2)


def test_trace_polygon_path_constant_speed_and_loops():
    v = regular_polygon(4, 0.1)
    t, xy = trace_polygon_path(v, speed=0.2, duration=10.0, rate=50.0)
    assert t.shape == (501,) and xy.shape == (501, 2)
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    # straight segments have exactly speed/rate; steps across a corner are shorter
    assert np.max(steps) == pytest.approx(0.2 / 50, rel=1e-9)
    assert np.median(steps) == pytest.approx(0.2 / 50, rel=1e-9)
    loops = 0.2 * 10.0 / polygon_perimeter(v)
    assert loops == pytest.approx(10.0 * 0.2 / (4 * 0.1 * np.sqrt(2)))


def test_simulated_imu_noise_free_encodes_the_path():
    t, xy = trace_polygon_path(pentagon(0.15), speed=0.25, duration=8.0)
    q, accel, gyro = simulate_arm_imu(t, xy, r_arm=0.6, roll=0.4)
    np.testing.assert_allclose(fingertip_from_orientation(q, 0.6), xy, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(accel, axis=1), 1.0)
    # gyro → planar rates → fingertip velocity (gradient of the path)
    velocity = 0.6 * euler_rates_from_gyro(q, gyro)
    np.testing.assert_allclose(velocity, np.gradient(xy, t, axis=0), atol=1e-9)
    # specific force of gravity in the sensor frame: R^T (0, 0, -1) in the z-down world
    r = Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]]))
    np.testing.assert_allclose(accel, r.inv().apply([0.0, 0.0, -1.0]), atol=1e-12)


def test_simulated_imu_polygon_mode_is_exact_and_chunkable():
    v = pentagon(0.15)
    t = np.arange(0, 500) / 50.0
    q, _, g = simulate_arm_imu(t, v, speed=0.2)
    np.testing.assert_allclose(fingertip_from_orientation(q), point_on_polygon(v, 0.2 * t), atol=1e-12)
    speed = np.linalg.norm(0.6 * euler_rates_from_gyro(q, g), axis=1)
    np.testing.assert_allclose(speed, 0.2, rtol=1e-9)
    q1, _, g1 = simulate_arm_imu(t[:200], v, path_kind="polygon")
    q2, _, g2 = simulate_arm_imu(t[200:], v, path_kind="polygon")
    np.testing.assert_allclose(np.vstack([q1, q2]), q, atol=1e-15)
    np.testing.assert_allclose(np.vstack([g1, g2]), g, atol=1e-12)


def test_simulated_imu_noise_is_seeded_and_sized():
    t, xy = trace_polygon_path(pentagon(), 0.2, 20.0)
    a = simulate_arm_imu(t, xy, orientation_noise_deg=1.0, gyro_noise_dps=2.0, seed=3)
    b = simulate_arm_imu(t, xy, orientation_noise_deg=1.0, gyro_noise_dps=2.0, seed=3)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    clean = simulate_arm_imu(t, xy)
    yaw_err = np.rad2deg(yaw_pitch_from_quaternion(a[0]) - yaw_pitch_from_quaternion(clean[0]))
    assert np.std(yaw_err) == pytest.approx(1.0, rel=0.1)
    assert np.std(a[2] - clean[2]) == pytest.approx(2.0, rel=0.1)


def test_simulated_imu_rejects_bad_input():
    t, xy = trace_polygon_path(pentagon(), 0.2, 2.0)
    with pytest.raises(InputError):
        simulate_arm_imu(t, xy[:-3], path_kind="samples")
    with pytest.raises(InputError):
        simulate_arm_imu(t[::-1], xy)
    bad = xy.copy()
    bad[3, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        simulate_arm_imu(t, bad)
    with pytest.raises(InputError):
        simulate_arm_imu(t, xy, r_arm=0.0)
    with pytest.raises(InputError):
        simulate_arm_imu(t, xy, gyro_noise_dps=-1.0)
    with pytest.raises(InputError):
        euler_from_quaternion(np.zeros((3, 4)))
