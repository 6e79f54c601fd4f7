"""Factories shared by the test suite (scenes rendered from motion capture)."""
