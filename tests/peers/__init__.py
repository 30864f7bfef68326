"""Peer models built by the tests: Pinocchio models of soagen topologies, the Kane cart."""
