"""elevnav."""
