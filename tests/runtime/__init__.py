"""Tests of soagen.runtime."""
