"""The virtual vessel on the basin plant: the same compiled basin step as the harness, driven by
decoded pulses through real sockets (lock-step), servo slew and thrust lag inside."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from gnc.hardware.actuators import UdpActuatorSink
from gnc.hardware.calibration import setpoints_from_f
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.netproto import UdpPoseSource
from gnc.hardware.virtual_vessel import BasinPlant, VirtualVessel
from gnc.models import fleet
from gnc.rt import runtime
from gnc.rt.runlog import RunLog
from gnc.sim.plant import ActuatorOverride, PlantConfig, plant_vector


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def test_basin_virtual_vessel_slews_the_servo_and_lags_the_thrust(tmp_path, rt):
    p = fleet.load("voyager")
    cfg = load_config(default_config_path("voyager"))
    cal = build_calibration(cfg, cfg.thruster_specs(p.thrusters))
    p_plant = plant_vector(
        p, PlantConfig(kind="basin", actuators=ActuatorOverride(quantise=False)), 0.01
    )
    plant = BasinPlant(
        rt[rt.manifest.plant.basin_step], azimuths=[1, 2], p_plant=p_plant, dt=0.01,
        nu_c=np.zeros(2),
    )  # fmt: skip
    pose_src = UdpPoseSource("127.0.0.1:0")
    host, port = pose_src.address
    vessel = VirtualVessel(
        plant=plant, calibration=cal, x0=np.zeros(12), actuator_bind="127.0.0.1:0",
        pose_target=f"{host}:{port}", mode="lockstep", dt_loop=0.02, log_path=tmp_path / "vv",
    )  # fmt: skip
    vhost, vport = vessel.address
    th = threading.Thread(target=vessel.run, kwargs={"duration_s": 2.0}, daemon=True)
    th.start()
    sink = UdpActuatorSink(f"{vhost}:{vport}")
    # port azimuth: 0.5 N towards 60 deg (inside its +-90 deg servo range)
    ang = math.radians(60.0)
    f = np.array([0.0, 0.5 * math.cos(ang), 0.5 * math.sin(ang), 0.0, 0.0])
    frame = cal.apply(setpoints_from_f(cal.specs, f))
    try:
        for k in range(100):
            sink.write(k * 0.02, frame.pulses_us, armed=True)
            time.sleep(0.002)
    finally:
        th.join(timeout=30)
        sink.close()
        pose_src.close()
    log = RunLog.load(tmp_path / "vv")
    f_cmd, f_act = log["f"], log["f_act"]
    # the decoded command is the commanded force from the first packet on
    np.testing.assert_allclose(f_cmd[-1], f, atol=0.01)
    theta = np.arctan2(f_act[:, 2], f_act[:, 1])
    mag = np.hypot(f_act[:, 1], f_act[:, 2])
    slew = p.thruster("port").slew_rate_rad_s
    assert np.all(np.abs(np.diff(theta[mag > 1e-9])) <= slew * 0.01 + 1e-9)
    # 60 deg at 2 rad/s takes 0.52 s; the thrust lags with 0.15 s
    assert theta[-1] == pytest.approx(ang, abs=1e-6)
    assert mag[5] < 0.5 * 0.5 and mag[-1] == pytest.approx(0.5, abs=0.01)
