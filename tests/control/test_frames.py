"""World -> body rotation signs, pinned by worked examples (computed by hand)."""

import math

import pytest

from gcs.control.frames import body_to_world, world_to_body, wrap_angle


@pytest.mark.parametrize(
    "v_world, yaw, v_body",
    [
        ((1.0, 0.0), 0.0, (1.0, 0.0)),            # facing +x: world +x is forward
        ((1.0, 0.0), math.pi / 2, (0.0, -1.0)),   # facing +y (left): world +x is to the right (body -y)
        ((0.0, 1.0), math.pi / 2, (1.0, 0.0)),    # facing +y: world +y is forward
        ((0.0, 1.0), -math.pi / 2, (-1.0, 0.0)),  # facing -y: world +y is behind
        ((1.0, 0.0), math.pi, (-1.0, 0.0)),       # facing -x: world +x is behind
        ((1.0, 1.0), math.pi / 4, (math.sqrt(2), 0.0)),  # heading 45 deg, moving along it
        ((0.0, 1.0), math.pi / 6, (0.5, math.sqrt(3) / 2)),  # yaw 30 deg: sin 30 fwd, cos 30 left
    ],
)
def test_world_to_body_worked_examples(v_world, yaw, v_body):
    assert world_to_body(*v_world, yaw) == pytest.approx(v_body, abs=1e-12)
    assert body_to_world(*v_body, yaw) == pytest.approx(v_world, abs=1e-12)


def test_wrap_angle():
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_angle(2 * math.pi + 0.1) == pytest.approx(0.1)
    assert -math.pi <= wrap_angle(math.pi) < math.pi
