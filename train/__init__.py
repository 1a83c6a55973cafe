"""Training and evaluation entry points (Stable-Baselines3): ``formation train`` and
``formation evaluate``. See docs/training.md."""
