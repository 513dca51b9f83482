# Where the law holds on case 2 (the gust): the sweep of envelope_loss.yaml
extends: envelope_loss
name: envelope_loss_case2
description: case 2 (the gust); the state link's loss probability
base: case2_wind
