"""`elevnav bench`: what the world and training cost on this machine (`world`, `train`), the
world's figures beside a reference loop driving RVO2 through pyrvo (`pyrvo`, also the ORCA
oracle the tests compare against). Experiment scripts live in the repository's `benchmarks/`."""
