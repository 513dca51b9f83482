# Where the law holds: the command link's loss probability, the state link's none
# Case 1, as envelope_loss.yaml, the loss moved to the other way (a vehicle holds the last
# command that reached it).
extends: envelope_loss
name: envelope_command_loss
description: case 1; the command link's loss probability
vary:
  links.state_loss: 0.0
  links.command_loss: {grid: [0.0, 0.1, 0.3, 0.5, 0.7, 0.9]}
