"""Procedural household-activity generator: our stand-in for the paper's VirtualHome dataset."""

# Bumped whenever a change alters generated data, so that a dataset's manifest says what made it.
GENERATOR_VERSION = '1.0.0'
