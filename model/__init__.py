"""The physical world: the MJCF robot and arena, a batch of MuJoCo simulations, eyes, rendering."""
