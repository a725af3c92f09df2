"""DiffuseLoco training: denoiser network, noise scheduler, normalizer, window sampler, training
loop with baselines, and ONNX export.

Public entry points (torch is required for all of them):

- `trainer.config.get_config(name)` -> `ExperimentConfig` (`walk`, `five-skill`, `small`, `tiny`,
  variants `tf-rhc`, `ddim`, `no-rhc`, written `BASE/VARIANT`);
- `trainer.policy.DiffusionPolicy` with `compute_loss(batch)` and
  `sample(states, prev_actions, goals, noise) -> actions` (raw units in and out);
- `trainer.train.train(data, cfg, out_dir)`; `trainer.rundir.load_run(run_dir)`;
- `trainer.export.export_run(run_dir, out)`, `export_random_checkpoint(path, config="tiny")`,
  `read_metadata(path)`; the checkpoint graph is `trainer.onnx_optimize.build_fused_model`
  (few fused ONNX Runtime nodes per denoising step) unless `graph="traced"`.
"""
