"""The closed loop: references and scenarios, disturbances, sensor models, the one scalar loop with
its Trajectory, the metrics of a run and runs as tables.

Modules:

- ``signals``: Scenario signals: references with exact derivatives, disturbance schedules,
  sensor models.
- ``disturbances``: Disturbance models ``d(t)`` (plant-input disturbance or load torque) and
  plant changes.
- ``sensors``: Sensor models: delay, quantisation, Gaussian noise, outliers and dropouts.
- ``simulate``: The one closed loop: a controller drives a plant through a scenario, sample by
  sample.
- ``metrics``: Performance metrics of one closed-loop run.
- ``tables``: Runs as tables: a :class:`adrc_mj.simulation.simulate.Trajectory` (or a batch of
  them) as a tidy pandas DataFrame with the unit of every column, and trace files (Parquet, CSV,
  MATLAB .mat).
"""
