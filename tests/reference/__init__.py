"""Tests of soagen.reference, the independent numerical solutions."""
