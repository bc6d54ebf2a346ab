"""Pieces every JACO task shares: the world, its state snapshot, concepts and the fast environment."""
