"""Tests of soagen.dynamics."""
