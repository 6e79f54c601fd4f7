"""The synthetic world: walks, bodies, mocap readers, rendered scenes and accuracy helpers.

Used by the demo, the benchmark, the tests and the evaluation harness; the
tracker core (`gaitwatch.tracker`) never imports it. Unlike the tracker,
this package reads files (motion capture trials).
"""
