"""The bulk (numpy, by byte layout) decoder agrees with per-message deserialization."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from terrainctl.io import load_log
from terrainctl.io.rawlayout import LayoutError, walk

from io_helpers import make_msg, ros2_store, write_mcap_messages

T0 = 1_600_000_000 * 10**9
JOINTS = ["left_wheel", "right_wheel", "front_left_wheel", "caster", "arm_joint"]

frames = st.sampled_from(["", "b", "base_link", "imu_link_long_name"])
joint_sets = st.lists(st.sampled_from(JOINTS), min_size=0, max_size=5, unique=True)
floats = st.floats(-1e3, 1e3, allow_nan=False, width=64)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(frames, joint_sets, st.data()), min_size=1, max_size=12))
def test_joint_states_with_changing_layouts(tmp_path, msgs):
    ts = ros2_store()
    items, expect_l, expect_e = [], [], []
    for i, (frame, names, data) in enumerate(msgs):
        vel = np.array([data.draw(floats) for _ in names])
        eff = np.array([data.draw(floats) for _ in names]) if data.draw(st.booleans()) else np.zeros(0)
        t = T0 + i * 10_000_000
        sec, ns = divmod(t, 10**9)
        items.append(("/joint_states", "sensor_msgs/msg/JointState", t,
                      make_msg(ts, "sensor_msgs/msg/JointState", header__stamp__sec=sec,
                               header__stamp__nanosec=ns, header__frame_id=frame, name=names,
                               velocity=vel, effort=eff)))
        if "left_wheel" in names:
            expect_l.append((t, vel[names.index("left_wheel")]))
            if eff.size:
                expect_e.append((t, eff[names.index("left_wheel")]))
    p = write_mcap_messages(tmp_path / "j.mcap", items)
    log = load_log([p])
    for ch, exp in (("wheel_omega_l", expect_l), ("motor_current_l", expect_e)):
        if not exp:
            assert ch not in log.channels
            continue
        np.testing.assert_allclose(log[ch].t, [e[0] * 1e-9 for e in exp], rtol=0, atol=1e-6)
        np.testing.assert_array_equal(log[ch].v, [e[1] for e in exp])


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300), st.sampled_from(["sensor_msgs/msg/Imu", "sensor_msgs/msg/JointState",
                                                 "std_msgs/msg/Float32MultiArray"]), st.booleans())
def test_walk_on_garbage_raises_layout_error_only(raw, msgtype, cdr):
    ts = ros2_store()
    try:
        lay = walk(raw, msgtype, ts.fielddefs, cdr=cdr)
    except LayoutError:
        return
    for off, base in lay.leaves.values():
        assert 0 <= off < len(raw)
