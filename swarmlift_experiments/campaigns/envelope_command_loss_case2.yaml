# Where the law holds on case 2 (the gust): the sweep of envelope_command_loss.yaml
extends: envelope_command_loss
name: envelope_command_loss_case2
description: case 2 (the gust); the command link's loss probability
base: case2_wind
