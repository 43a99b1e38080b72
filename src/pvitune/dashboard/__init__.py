"""The clinician's dashboard: a viser web app that watches one device and tunes it over Zenoh (`pvitune.link`).

`server` (the hardened viser server), `device_session` (the device as the dashboard sees it), `curve_draft` (the
edit being prepared), `live_data` (telemetry ring and strides), `layout` (where panels go and the panel contract),
`panels/` (one module per panel) and `app` (which puts them together and runs the refresh loop). Never imports
`pvitune.device`: the device is reached only over the wire.
"""
