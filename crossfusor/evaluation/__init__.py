"""Evaluation: forecast metrics, the benchmark command and its figures."""
