"""The experiments: compare and its configuration, the model registry, user models, compare's
report, the learned baseline, a study's scenario as data and its text forms, sweeps, robustness
studies and the paper's reproduction.

Modules:

- ``compare``: The comparison experiment (``adrc-mj compare``): ADRC structures on one plant,
  one scenario, over many noise seeds.
- ``compare_config``: The configuration of ``adrc-mj compare`` as plain data
  (:class:`CompareConfig`), resolved by :func:`adrc_mj.studies.compare.resolve`.
- ``registry``: The registry of plant models: one :class:`ModelSpec` per model, read by every
  user.
- ``user_model``: A user's MJCF as a model of the studies: ``--model FILE.xml --actuator NAME
  --output JOINT[:angle|:speed]``.
- ``report``: The comparison's outputs: the metrics over seeds as a text table, JSON and CSV,
  the figure, and the units and summary a recording of it shows
  (:mod:`adrc_mj.studies.compare`).
- ``baseline``: The learned baseline against ADRC and PID: the same seeds, the same scenarios.
- ``scenario_spec``: A study's scenario as plain data (:class:`ScenarioSpec`): filtered
  reference steps, load steps and load models, a sensor with faults, plant changes; the models'
  default scenarios (:mod:`adrc_mj.studies.registry`) and what compare and the sweeps run are
  ScenarioSpecs.
- ``scenario_text``: Text and table forms of the disturbance, sensor-fault and plant-change
  models.
- ``sweep``: Sweeps: declarative studies over controller, plant and scenario parameters.
- ``robustness``: The robustness study (``adrc-mj robustness``): b0 mismatch, plant uncertainty,
  sensor quality, on the sweep engine.
- ``paper``: Reproduce the paper on its LTI plants: every figure, every number, every claim with
  a verdict.
"""
