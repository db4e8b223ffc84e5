"""elevnav: robots that enter crowded elevators, with deep RL and an active clear-path beep.

Importing the package registers the Gymnasium environments `elevnav/ElevatorEntry-v0` and
`elevnav/ElevatorExit-v0`.
"""

from elevnav.envs import ENV_ID, register_envs

__version__ = "0.1.0"
__all__ = ["ENV_ID", "__version__"]

register_envs()
