"""``formation train --backend rllib``: PPO on Ray RLlib over the batched simulator
(IPPO, or MAPPO with a centralised critic), exported as a follower ``agents.load`` accepts.
Needs the ``rllib`` extra (``pip install -e ".[rllib]"``); docs/distributed.md."""
