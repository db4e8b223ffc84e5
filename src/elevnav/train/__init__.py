"""Training: imitation from ORCA, then deep V-learning with a replay memory (paper IV-B)."""

from elevnav.train.config import TrainConfig, load_train_config
from elevnav.train.trainer import train

__all__ = ["TrainConfig", "load_train_config", "train"]
