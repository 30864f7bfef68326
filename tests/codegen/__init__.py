"""Tests of soagen.codegen."""
