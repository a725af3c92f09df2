"""The inference server: ONNX Runtime engine, Zenoh queryable with batching, checkpoint registry,
FastAPI control surface. Never imports torch.

Public entry points:
- `server.engine.InferenceEngine.from_path(path, EngineConfig())` and `NoiseSource(seed)`:
  a validated checkpoint usable on its own (`infer` for (B,h,·) batches, `infer_one` for one request).
- `server.config.ServerSettings(...)`: typed settings (env prefix `DIFFUSELOCO_`).
- `server.runner.start_server(settings)` (context manager) / `run_server(settings, stop_event)`:
  the whole server (Zenoh + uvicorn) in-process.
- `diffuseloco serve ...` (`server.cli`): the same from the command line.
"""
