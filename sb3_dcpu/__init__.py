"""sb3-dcpu: Dual Conservative Policy Update, a model-based RL algorithm for Stable-Baselines3."""

from sb3_dcpu.dcpu import DCPU
from sb3_dcpu.envs import register_envs
from sb3_dcpu.policies import DCPUPolicy, MlpPolicy
from sb3_dcpu.trust_regions import (
    AdaptiveTrustRegion,
    FixedTrustRegion,
    LinearTrustRegion,
    NoTrustRegion,
    ScheduleTrustRegion,
    TrustRegion,
)

__version__ = "0.2.0.dev0"

register_envs()

__all__ = [
    "DCPU",
    "AdaptiveTrustRegion",
    "DCPUPolicy",
    "FixedTrustRegion",
    "LinearTrustRegion",
    "MlpPolicy",
    "NoTrustRegion",
    "ScheduleTrustRegion",
    "TrustRegion",
]
