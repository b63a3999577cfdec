"""Controllers layer: what drives the AVs besides the learned policy (IDM, FollowerStopper, PI), the speed planner."""
