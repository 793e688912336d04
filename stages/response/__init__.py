"""Reactive response (paper section 8.4): robot decisions from anticipations, and their scoring."""
