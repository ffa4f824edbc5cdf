"""PyBullet bridge: the simulated robot behind the hardware-driver contract."""
