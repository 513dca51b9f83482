# Where the law holds on the paper's nominal mission: the sweep of envelope_loss.yaml
extends: envelope_loss
name: envelope_loss_nominal
description: the paper's nominal mission; the state link's loss probability
base: nominal
