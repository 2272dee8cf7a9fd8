"""The process harness shared by the tests, the examples and the benchmarks: start nodes, talk to them.

Not used by the nodes themselves.
"""
