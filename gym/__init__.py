"""sagabot.gym: the paper's task as Gymnasium environments, one robot (``ArenaCentreEnv``) or N
stepped as one batch (``ArenaCentreVectorEnv``); ``pip install 'sagabot[gym]'``.

Importing this package registers ``sagabot/ArenaCentre-v0``. Gymnasium 1.x loads no plugins, so
either import it (``import sagabot.gym``, or ``gymnasium.register_envs(sagabot.gym)``) or name it
in the id, which makes Gymnasium import it:

    env = gymnasium.make("sagabot.gym:sagabot/ArenaCentre-v0")
    envs = gymnasium.make_vec("sagabot.gym:sagabot/ArenaCentre-v0", num_envs=480,
                              vectorization_mode="vector_entry_point")

Registering imports neither MuJoCo nor the environments; making one does.
"""

from __future__ import annotations

import gymnasium

#: The environment's Gymnasium id.
ENV_ID = "sagabot/ArenaCentre-v0"


def register_envs() -> None:
    """Register ``sagabot/ArenaCentre-v0`` (once; again is a no-op)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="sagabot.gym.env:ArenaCentreEnv",
            vector_entry_point="sagabot.gym.vector_env:ArenaCentreVectorEnv",
        )


register_envs()
