"""Helpers shared by the test folders; conftest.py files only define fixtures and import from here.

- `queries`: robot-side inference queries in tests, through the one `InferenceClient`
- `servers`: the test token, server settings, a `diffuseloco serve` child, fake robot presence
- `onnx_models`: small signature-correct ONNX checkpoints built with `onnx.helper`
- `scripted_policy`: a real Zenoh queryable with deterministic, scripted plans and faults
- `datasets`: a tiny synthetic dataset in sim/'s zarr layout
- `report`: the reliability suite's results sink and a Prometheus sample reader
- `stream_process`: request streams in a child process (`python -m tests.support.stream_process`)
- `robot_harness`: a real robot loop in a thread, instrumented for the fault tests
- `waiting`, `browser`, `rerun`, `zenoh_acl`: polling, headless Chromium, .rrd reading, make_acl.py

The load generator (`RequestStream`) is product code, `robot_client/request_stream.py`, since
`scripts/soak.py` runs it too.
"""
