"""Drawing the elevator: frames for `render()`, and later figures and animations."""
