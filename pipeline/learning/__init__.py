"""Monitoring baselines: windows and spectral features, estimators, the training app and its plots."""
