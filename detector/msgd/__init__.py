"""S4: the multi-scale oriented grasp-rectangle detector."""
