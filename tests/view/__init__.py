"""Tests of soagen.view (the animation page)."""
