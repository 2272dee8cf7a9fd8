"""Data sets: synthetic generators with planted ground truth, raw recordings, the embedded sample data.

They test code and feed the benchmarks and examples; they are no evidence that the method works.
Neither core/ nor nodes/ imports from here.
"""
