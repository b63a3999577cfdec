"""Simulation layer: IDM, the AV safety wrappers, the fuel model, the batched simulator, lane changes, stress tests."""
