"""Tests of soagen.model."""
