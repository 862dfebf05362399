"""ber_torchrl: Back-stepping Experience Replay on TorchRL."""
