"""Simulation: the PyBullet world, the DIGIT-fingered Panda and the manipulated objects."""
