"""Register-level chip models, filled from the physics' sensor samples via ``feed(sample)``."""
