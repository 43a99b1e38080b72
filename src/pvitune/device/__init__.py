"""The device process (`pvitune device`): the real-time loop, backends (sim, osl) and the Zenoh node.

See docs/device.md. `DeviceRuntime(DeviceOptions(...))` runs one device in-process; `pvitune device` wraps it
with signal handling, `--duration` and `--stats-json`.
"""
