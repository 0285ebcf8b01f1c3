"""palpation_ros.sensors.point_cloud: the PointCloud2 codec, on sensor_msgs, mcap-ros2-support and
hand-made clouds (big-endian float64, padded rows) and its errors."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from palpation_ros.bags.msgdefs import message_definition
from palpation_ros.sensors.point_cloud import CLOUD_FIELDS, Field, decode_cloud, encode_cloud

RNG = np.random.default_rng(0)
POINTS, NORMALS = RNG.normal(size=(50, 3)), RNG.normal(size=(50, 3))


def cloud(fields, point_step, data, width=None, height=1, is_bigendian=False, row_step=None):
    width = len(data) // point_step if width is None else width
    return SimpleNamespace(fields=list(fields), point_step=point_step, data=data, width=width, height=height,
                           is_bigendian=is_bigendian, row_step=width * point_step if row_step is None else row_step)


def test_round_trip_is_float32_exact():
    fields, point_step, data = encode_cloud(POINTS, NORMALS)
    assert fields == CLOUD_FIELDS and point_step == 24 and len(data) == 50 * 24
    points, normals = decode_cloud(cloud(fields, point_step, data))
    np.testing.assert_array_equal(points, POINTS.astype(np.float32))
    np.testing.assert_array_equal(normals, NORMALS.astype(np.float32))


def test_sensor_msgs_and_mcap_ros2_messages_decode():
    from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
    from sensor_msgs.msg import PointCloud2, PointField

    fields, point_step, data = encode_cloud(POINTS, NORMALS)
    ros = PointCloud2(height=1, width=50, point_step=point_step, row_step=50 * point_step, data=data,
                      fields=[PointField(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count)
                              for f in fields])
    np.testing.assert_allclose(decode_cloud(ros)[0], POINTS, atol=1e-6)
    type_name = "sensor_msgs/msg/PointCloud2"
    encoded = serialize_dynamic(type_name, message_definition(type_name))[type_name](
        {"height": 1, "width": 50, "fields": [f._asdict() for f in fields], "point_step": point_step,
         "row_step": 50 * point_step, "data": data, "is_bigendian": False, "is_dense": True})
    decoded = generate_dynamic(type_name, message_definition(type_name))[type_name](bytes(encoded))
    np.testing.assert_allclose(decode_cloud(decoded)[1], NORMALS, atol=1e-6)


def test_big_endian_float64_with_other_fields_and_padded_rows():
    # rgb (uint32) first, normals before the points, 4 padding bytes per point, 8 per row.
    dtype = np.dtype({"names": ["rgb", "normal_x", "normal_y", "normal_z", "x", "y", "z"],
                      "formats": [">u4"] + [">f8"] * 6, "offsets": [0, 8, 16, 24, 32, 40, 48], "itemsize": 60})
    points = np.zeros(6, dtype)
    for k, axis in enumerate("xyz"):
        points[axis], points[f"normal_{axis}"] = POINTS[:6, k], NORMALS[:6, k]
    rows = np.zeros((2, 3 * 60 + 8), np.uint8)
    rows[:, :180] = points.view(np.uint8).reshape(2, 180)
    fields = [Field("rgb", 0, 6, 1)] + [Field(name, dtype.fields[name][1], 8, 1) for name in dtype.names[1:]]
    decoded = decode_cloud(cloud(fields, 60, rows.tobytes(), width=3, height=2, is_bigendian=True, row_step=188))
    np.testing.assert_array_equal(decoded[0], POINTS[:6])
    np.testing.assert_array_equal(decoded[1], NORMALS[:6])


def test_errors_name_the_problem():
    fields, point_step, data = encode_cloud(POINTS, NORMALS)
    with pytest.raises(ValueError, match="lacks field.*normal_z"):
        decode_cloud(cloud(fields[:5], point_step, data))
    wrong = [f._replace(datatype=9) if f.name == "y" else f for f in fields]
    with pytest.raises(ValueError, match="field y has unsupported datatype 9"):
        decode_cloud(cloud(wrong, point_step, data))
    with pytest.raises(ValueError, match="1176 data bytes, expected 1 rows of 1200"):
        decode_cloud(cloud(fields, point_step, data[:-24], width=50))
    wide = [f._replace(datatype=8) if f.name == "normal_z" else f for f in fields]
    with pytest.raises(ValueError, match="normal_z .* ends beyond its point_step 24"):
        decode_cloud(cloud(wide, point_step, data))
    with pytest.raises(ValueError, match=r"\(N, 3\) points and normals"):
        encode_cloud(POINTS, NORMALS[:, :2])
