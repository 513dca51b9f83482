# What each part of the robust law passes of a noisy estimate: envelope_ablation (the robust
# law whole and with each part off in turn, on realistic with both sensors) with 2 m of white
# position noise a tick, where the robust law starts to lose cases (envelope_noise).
extends: envelope_ablation
name: envelope_ablation_noise
description: the four cases, the robust law with each part off in turn; realistic with 2 m of white position noise
vary:
  estimate.position_noise: 2.0
