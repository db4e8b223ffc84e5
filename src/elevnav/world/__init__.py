"""The simulated elevator: geometry, scenarios, the crowd and the batched world dynamics."""
