"""Evaluation of kinetrack's methods: model training, cross-validation, reference scoring and
studies on simulated patients. Benchmarks (`kinetrack.bench`), scripts and tests import it; the
runtime path (source, io, calibrate, estimate, analyse, present, serve, session) never does
(tests/test_runtime_imports.py)."""
