"""Benchmark environments re-created for Falcon (Gymnasium API), registered under ``falcon/``.

This package knows nothing of policies; heavy simulators (robosuite, metaworld) are imported lazily.
"""
