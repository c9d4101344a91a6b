"""The board's reports in SI, by hand (mbase_driver.state)."""

import math
from dataclasses import replace

import pytest

from mbase_driver import BaseConfig
from mbase_driver.codec import AnalogReport, MotorReport
from mbase_driver.state import ir_state, motor_state

REPORT = MotorReport(
    y_mm=-250, x_mm=1500, heading_deg=90, left_raw=100, right_raw=200, battery_raw=3000
)


def test_a_motor_report_in_si():
    odometry, wheels, battery = motor_state(REPORT, 7.5, BaseConfig())
    assert (odometry.stamp_s, odometry.x_m, odometry.y_m) == (7.5, 1.5, -0.25)
    assert odometry.yaw_rad == pytest.approx(math.pi / 2) and odometry.yaw_deg == 90.0
    # a raw wheel speed count is 1.20482 mm/s
    assert (wheels.left_m_s, wheels.right_m_s) == pytest.approx((0.120482, 0.240964))
    assert wheels.yaw_rate_rad_s == pytest.approx(0.120482 / 0.41)  # (right - left) / wheelbase
    assert wheels.speed_m_s == pytest.approx(0.180723)
    # 12-bit ADC of 5 V behind a 1.512 / 0.512 divider
    assert battery.volts == pytest.approx(3000 * 5 / 4096 * 1.512 / 0.512)
    assert battery.stamp_s == wheels.stamp_s == 7.5


def test_wheel_order_and_yaw_sign_are_settings():
    config = replace(BaseConfig(), wheels_swapped=True, yaw_rate_sign=-1, wheelbase_m=0.5)
    _, wheels, _ = motor_state(REPORT, 0.0, config)
    assert (wheels.left_m_s, wheels.right_m_s) == pytest.approx((0.240964, 0.120482))
    assert wheels.yaw_rate_rad_s == pytest.approx(-1 * (0.120482 - 0.240964) / 0.5)


@pytest.mark.parametrize(
    ("heading_deg", "yaw_rad"), [(0, 0.0), (180, math.pi), (-180, -math.pi), (-90, -math.pi / 2)]
)
def test_the_heading_in_radians_within_atan2s_range(heading_deg, yaw_rad):
    odometry, _, _ = motor_state(replace(REPORT, heading_deg=heading_deg), 0.0, BaseConfig())
    assert odometry.yaw_rad == pytest.approx(yaw_rad, abs=1e-15)
    assert -math.pi <= odometry.yaw_rad <= math.pi


def test_an_analog_report_in_si():
    ir = ir_state(AnalogReport((1501, 1500, 0), (0, 3)), 2.0, BaseConfig(ir_obstacle_raw=1500))
    assert ir.stamp_s == 2.0
    assert ir.analog_v == pytest.approx((1501 * 5 / 4096, 1500 * 5 / 4096, 0.0))
    assert ir.analog_obstacle == (True, False, False)  # above the threshold, not at it
    assert ir.digital_obstacle == (False, True)
    assert ir.obstacle
    assert not ir_state(AnalogReport((0, 0, 0), (0, 0)), 0.0, BaseConfig()).obstacle
