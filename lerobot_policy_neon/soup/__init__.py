"""Cross-embodiment data soup: several LeRobot datasets -> one G1-layout LeRobot v3 dataset."""
