"""Planning: the TTC cost, trajectory optimizers, and the MPC agents built on them."""
