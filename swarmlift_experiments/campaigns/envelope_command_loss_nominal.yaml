# Where the law holds on the paper's nominal mission: the sweep of envelope_command_loss.yaml
extends: envelope_command_loss
name: envelope_command_loss_nominal
description: the paper's nominal mission; the command link's loss probability
base: nominal
