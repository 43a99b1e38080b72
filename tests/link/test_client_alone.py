"""DeviceClient without a device: no reply is an error, discovery fails clearly, close is bounded."""

from __future__ import annotations

import time

import pytest

from pvitune.device.launch import free_tcp_port
from pvitune.link import DeviceClient, DiscoveryError, LinkError, NoReply


def test_no_device_means_no_reply_not_a_hang():
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with DeviceClient([endpoint], "ghost", wait=0.2, timeout=0.3) as client:
        assert client.connected is False and client.list_devices() == []
        for call in (client.status, client.config, client.ping, lambda: client.command("set_mode", {"mode": "off"})):
            started = time.monotonic()
            with pytest.raises(NoReply):
                call()
            assert time.monotonic() - started < 5.0
        assert issubclass(NoReply, LinkError)
        assert client.drain_telemetry() == [] and client.latest_telemetry is None


def test_discovery_without_devices_raises():
    with pytest.raises(DiscoveryError, match="no device"):
        DeviceClient([f"tcp/127.0.0.1:{free_tcp_port()}"], None, discover_timeout=0.3)


def test_bad_device_id_is_refused():
    with pytest.raises(ValueError, match="device id"):
        DeviceClient([f"tcp/127.0.0.1:{free_tcp_port()}"], "Bad/Id", wait=0)
