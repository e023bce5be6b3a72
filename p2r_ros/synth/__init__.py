"""Procedural household-activity generator: our stand-in for the paper's VirtualHome dataset."""
