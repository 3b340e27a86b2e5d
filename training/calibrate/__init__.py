"""`tipforce calibrate`: real recordings → a calibrated simulator → a better estimator.

``pipeline`` runs it (split, calibrate the simulator, simulate, retrain and re-adapt,
score; ``run`` and ``CalibrateConfig``), ``estimators`` holds the rows it compares,
``report`` writes report.json/.md. Nothing is imported here: ``tipforce --help`` loads
``training.calibrate.cli``, which must stay free of numpy and torch.
"""
