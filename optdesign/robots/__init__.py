"""Robot chains built from the data files in ``robots/``."""

from optdesign.robots.chain import Robot, load_robot
from optdesign.robots.spec import ChainSpec, read_chain_spec

__all__ = ["ChainSpec", "Robot", "load_robot", "read_chain_spec"]
