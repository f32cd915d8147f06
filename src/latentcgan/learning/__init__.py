"""Learning: the networks G, E and D, the cGAN's loss terms, the training loop and the quick
quality figures measured during training. May import ``world`` and the cross-cutting modules,
never planning, motion, recording or experiments."""
