"""Connect to a pvitune device, print its status, raise its stance stiffness by 10 %.

Usage: python push_stiffness.py [ENDPOINT] [DEVICE_ID]   (defaults: tcp/127.0.0.1:7447 sim)
"""
import sys

from pvitune.link import DeviceClient

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp/127.0.0.1:7447"
device_id = sys.argv[2] if len(sys.argv) > 2 else "sim"
with DeviceClient([endpoint], device_id, wait=5.0) as device:
    status = device.status()  # raises NoReply (a LinkError) if the device is not there
    print(f"{device_id}: mode {status['mode']} (asked {status['mode_requested']}), config v{status['config_version']}, "
          f"{status['loop']['rate_hz']:.1f} Hz, faults {status['faults'] or 'none'}")
    current = device.config()
    stiffness = current["config"]["impedance"]["stiffness"]
    raised = [round(k * 1.1, 6) if pct < 62 else k for pct, k in zip(stiffness["pct"], stiffness["value"])]
    reply = device.set_config({"impedance": {"stiffness": {"value": raised}}}, expected_version=current["version"])
    print(f"accepted as version {reply['version']}" if reply["ok"] else f"refused: {reply['error']} {reply['fields']}")
