"""The simulated Unitree Go1: MJCF, PD loop, randomization, expert gaits, dataset and evaluation.

Public entry points:
    sim.env.Go1Env, EnvConfig, Observation, STAND_ACTION     the robot (50 Hz actions, 500 Hz PD)
    sim.randomization.Dynamics, sample_dynamics              per-episode physics
    sim.experts.EXPERTS                                      model-based gaits by name
    sim.history.ProprioHistory                               the (s_k, a_{k-1}, g_k) token buffer
    sim.receding_horizon.RecedingHorizon                     a sequence policy stepped as the robot steps it
    sim.dataset.LocomotionDataset, DatasetAttrs, write_dataset  the zarr layout (its one owner)
    sim.collect.CollectConfig, collect                       `diffuseloco collect`
    sim.evaluation.{rollout, metrics, policies, suites}      `diffuseloco eval`
"""
