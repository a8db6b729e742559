"""Pixel targets reach the head through the web console (its WebSocket's `command`) and Zenoh's
`target` key, as every live command does (on the pty emulator; each waits on a condition)."""
from __future__ import annotations

import dataclasses

import pytest
from test_live_session import config_on, servo_deg, wait_for

from pantilt.controller.camera import model
from pantilt.controller.geometry import kinematics as kin
from pantilt.controller.live.commands import CommandError
from pantilt.controller.settings.camera_config import CameraConfig
from pantilt.sim.bus import SimBus

CAMERA = CameraConfig.from_hfov(640, 480, 60.0)


@pytest.fixture
def sim():
    with SimBus() as bus:
        yield bus


def head_with_camera(sim):
    return dataclasses.replace(config_on(sim.port_path), camera=CAMERA)


def test_the_web_console_takes_pixel_targets_as_its_websocket_does(sim):
    from pantilt.controller.web.console import Console

    console = Console(head_with_camera(sim)).start()
    try:
        console.command({"pixel": [160.0, 360.0], "age_s": 0.0})    # left of and below the centre
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 160.0, 360.0)))
        wait_for(lambda: abs(servo_deg(sim, 1) - pan_seen) < 0.2 and abs(servo_deg(sim, 2) - tilt_seen) < 0.2,
                 what="the head to centre the pixel")
        assert pan_seen > 10.0 and tilt_seen < -5.0
        with pytest.raises(CommandError, match=r"a pixel target: unknown key 'pan'"):
            console.command({"pixel": [1, 2], "pan": 3})
    finally:
        console.close()


@pytest.mark.slow
def test_a_pixel_put_on_zenohs_target_key_is_followed(tmp_path):
    pytest.importorskip("zenoh")
    from test_zenoh_local import Served
    from test_zenoh_local import wait_for as wait_zenoh

    from pantilt.controller.network.remote import open_remote_head
    from pantilt.controller.settings.head_file import load_config

    path = tmp_path / "head.yaml"
    path.write_text("name: c\ncamera:\n  width_px: 640\n  height_px: 480\n  hfov_deg: 60\n")
    served = Served("c", config=load_config(str(path)))
    served.server.start()
    try:
        pan_seen, tilt_seen = (float(a) for a in kin.principal_angles(
            model.pixel_to_direction(CAMERA, 0.0, 0.0, 320.0, 100.0)))
        with open_remote_head("c", connect=[served.endpoint]) as head, head.follow() as live:
            live.command({"pixel": [320.0, 100.0], "age_s": 0.0})     # seen once, 140 px above the centre
            wait_zenoh(lambda: abs(head.state()["pan"] - pan_seen) < 0.2
                       and abs(head.state()["tilt"] - tilt_seen) < 0.2, "the head to centre the pixel")
        assert tilt_seen > 10.0
    finally:
        served.server.close()
