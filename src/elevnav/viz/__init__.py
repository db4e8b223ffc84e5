"""Drawing the elevator: frames for `render()`, trajectory figures (Figs 3-4 style) and
animations."""
